"""Saliency methods behind one protocol and one lazy registry (see `methods.registry`)."""
