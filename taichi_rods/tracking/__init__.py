"""Post-processing of tracked trajectories, measured or simulated (`drift_correction`)."""
