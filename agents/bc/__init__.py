"""Behaviour cloning: a TRPO policy and value function fitted to a demonstrator's episodes."""
