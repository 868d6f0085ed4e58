# Local sweeps as submitit processes, the same code path as Slurm without a cluster:
#   pbga -m hydra/launcher=submitit_local robot=hermes,pioneer seed=0,1,2
# (the fields of hydra-submitit-launcher's LocalQueueConf; pip install "pbga_torch[slurm]").
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 60
cpus_per_task: 1
gpus_per_node: 0
tasks_per_node: 1
mem_gb: 4
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
