# Batch evaluation (cobra_cli/batch, `cobra batch`): each map is one `cobra plan` in its own subprocess.
# Concurrent jobs with the local executor; 0 = os.cpu_count().
workers: 0
# Wall-clock limit per map (the whole `cobra plan` subprocess, interpreter start included), s. A map that
# exceeds it is killed (its whole process group) and reported as a row with status "timeout".
timeout_s: 900.0
# Threads each job's numerical libraries (OMP/OpenBLAS/MKL) and the NMPC's multi-start
# (COBRA_SOLVE_THREADS, a cap on nmpc.solve_threads) may use: 1 so that N workers use N cores.
threads_per_job: 1
# Longest error message kept in results.csv, characters.
max_error_chars: 300
# Seconds to wait for a Dask scheduler given with --scheduler ADDRESS.
dask_connect_timeout_s: 10.0
# --repeats K: runs 1..K-1 of a map start from its start pose moved by a uniform offset within these
# amplitudes (x and y, m; yaw, degrees), seeded by the map's run name and the run index.
start_jitter_xy_m: 0.01
start_jitter_yaw_deg: 1.0
# The 95 % interval of a success rate: cluster bootstrap over maps with this many resamples, fixed seed.
bootstrap_resamples: 2000
bootstrap_seed: 0
