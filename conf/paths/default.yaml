# Where things live. Every path can be moved with an environment variable.
data_dir: ${oc.env:CG_DATA_DIR,${oc.env:HOME}/.cache/cg/data}  # verified downloads (python -m cg.data fetch)
cache_dir: ${oc.env:CG_CACHE_DIR,${oc.env:HOME}/.cache/cg}
features_dir: ${paths.cache_dir}/features  # per-image feature stores, one per (arch, weights)
output_dir: ${oc.env:CG_OUTPUT_DIR,outputs}  # Hydra job folders, sweep studies, reports (relative: to where you run)
