"""Depth sources: how deep each kind of body presses into the gel, each measured its own way (see ``source.py``)."""
