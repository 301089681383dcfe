"""The data wing: faults, the fault protocol and its calibration, episodes, dataset files.

Faults -> episodes (controller + push in MuJoCo) -> Parquet shards. Imports no other wing.
"""
