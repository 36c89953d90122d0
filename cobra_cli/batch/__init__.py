"""Batch evaluation over many maps (``cobra batch``): one ``cobra plan`` subprocess per map, run locally
(concurrent.futures) or on a Dask cluster, collected into results.csv, summary.json and a figure."""
