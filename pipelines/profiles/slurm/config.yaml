# Snakemake profile for SLURM clusters (snakemake-executor-plugin-slurm):
#   .venv/bin/snakemake -s pipelines/Snakefile --profile pipelines/profiles/slurm
# Threads per job come from each rule's `threads` (cpus_per_task); runtime from its
# resources (abrade: `abrade_minutes` in the sweep config). Set your account and partition.
executor: slurm
jobs: 100
latency-wait: 60
retries: 1
rerun-incomplete: true
printshellcmds: true
default-resources:
  slurm_account: "CHANGE_ME"
  slurm_partition: "CHANGE_ME"
  runtime: 60
  mem_mb: 4000
