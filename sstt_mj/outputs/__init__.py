"""What a run leaves behind: the run folder, report, figures, rerun replay and offscreen video."""
