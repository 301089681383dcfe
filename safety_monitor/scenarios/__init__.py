"""The scenarios wing: push runs with monitor and fallback, studies, thresholds, pictures, video."""
