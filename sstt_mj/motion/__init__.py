"""Ground motions: record readers, the processing a shake table needs, and the embedded synthetic default."""
