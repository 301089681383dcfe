"""The runtime wing: what a control stack embeds to monitor a robot online.

The predictor directory format and loader, the NumPy CNN, and the fall monitors. It imports no
torch and no offline wing (``data``, ``learning``, ``scenarios``); a test checks it.
"""
