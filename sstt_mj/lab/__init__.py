"""Experiments on the rig beside a substructured test: force-tracking test, closed-loop FRF, identification plant, dm_env environment."""
