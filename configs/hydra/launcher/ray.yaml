# Ray sweeps (local or an existing cluster): pip install "pbga_torch[ray]" (55 packages
# more than the base install, so best in an environment of its own), then
#   pbga -m hydra/launcher=ray robot=hermes,pioneer seed=0,1,2
# benchmarks/ray_sweep.sh runs one against a local cluster.
# (the fields of hydra-ray-launcher's RayLauncherConf).
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  init:
    # null starts a local Ray; "auto" or "ray://HOST:10001" joins a cluster.
    address: null
    # hydra-ray-launcher sets 75 MB here when the key is missing, and ray.init refuses
    # object_store_memory when it joins a running cluster; null lets Ray choose.
    object_store_memory: null
  remote:
    # One CPU a job: jobs run torch with one thread (threads: 1), so two run side by
    # side on two cores, as with joblib's n_jobs: 2.
    num_cpus: 1
