"""Launcher scripts: train, evaluate, record and benchmark. Run each with `python -m launch.<name>`."""
