"""Parameter studies: the sweep specification and runner, and the stability/feasibility maps."""
