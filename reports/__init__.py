"""The comparison report: every validation result beside the paper's numbers, as HTML and PDF.

Entry point: `reports.build.build_report(results_dir, bench_file, out_dir)`.
"""
