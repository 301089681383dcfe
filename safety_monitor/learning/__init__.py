"""The learning wing: windows and labels, torch CNNs, training, evaluation, metrics, baselines.

Datasets (``data``) -> trained networks -> a predictor directory (``runtime``'s format).
"""
