# Snakemake 9 profile: run every rule as a SLURM job (pip install -e ".[slurm]": the plugin >= 2.8).
#   snakemake --profile profiles/slurm --configfile config/small.yaml
#
# Site settings come from environment variables (nothing here names a particular cluster):
#   SPECTROPOL_SLURM_PARTITION     partition for every job; unset/empty: the cluster's default
#   SPECTROPOL_SLURM_ACCOUNT       account (-A); unset/empty: the plugin guesses one, or none
#   SPECTROPOL_SLURM_MEM_MB_PER_CPU  memory per CPU (MB) for a site that allocates per CPU;
#                                  unset/empty: each rule's total mem_mb (pipeline.resources)
# e.g.  SPECTROPOL_SLURM_PARTITION=short SPECTROPOL_SLURM_ACCOUNT=lab42 snakemake --profile profiles/slurm
# A site may also keep them in a file and `source` it (e.g. `. ~/.spectropol-slurm.sh`).
#
# Tuned for a cluster WITHOUT job accounting (e.g. the single-node test cluster of
# .ci/slurm_up.sh): sacct cannot answer there, so job states come from squeue, which keeps
# finished jobs for MinJobAge seconds (600 in .ci/slurm_up.sh; keep it >= 3 x the initial
# wait below). On a site with slurmdbd, drop slurm-status-command.
executor: slurm
jobs: 4                    # SLURM jobs in flight; the scheduler queues the rest
latency-wait: 10           # s to wait for outputs to appear on the shared filesystem
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
slurm-status-command: squeue
slurm-no-account: true
slurm-init-seconds-before-status-checks: 2
# Rules override mem_mb/runtime with their own resources: (mem_mb in MB, runtime in minutes);
# cpus_per_task follows each rule's threads:. The site values are Python expressions that read
# the variables above (an empty value means "not set" to the SLURM plugin).
default-resources:
  - mem_mb=1000
  - runtime=20
  - "slurm_partition=__import__('os').environ.get('SPECTROPOL_SLURM_PARTITION', '')"
  - "slurm_account=__import__('os').environ.get('SPECTROPOL_SLURM_ACCOUNT', '')"
  - "mem_mb_per_cpu=int(__import__('os').environ.get('SPECTROPOL_SLURM_MEM_MB_PER_CPU') or 0)"
