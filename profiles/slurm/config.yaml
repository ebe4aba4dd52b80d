# Snakemake 9 profile: run every rule as a SLURM job (snakemake-executor-plugin-slurm >= 2).
#   snakemake --profile profiles/slurm --configfile config/small.yaml
# Tuned for a cluster WITHOUT job accounting (e.g. the single-node test cluster of
# .ci/slurm_up.sh): sacct cannot answer there, so job states come from squeue, which keeps
# finished jobs for MinJobAge seconds (600 in .ci/slurm_up.sh; keep it >= 3 x the initial
# wait below). On a site with slurmdbd, drop slurm-status-command / slurm-no-account (or set
# an account with `slurm_account`) and set slurm_partition to one of its partitions.
executor: slurm
jobs: 4                    # SLURM jobs in flight; the scheduler queues the rest
latency-wait: 10           # s to wait for outputs to appear on the shared filesystem
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
slurm-status-command: squeue
slurm-no-account: true
slurm-init-seconds-before-status-checks: 2
# Rules override these with their own resources: (mem_mb in MB, runtime in minutes);
# cpus_per_task follows each rule's threads:.
default-resources:
  - mem_mb=1000
  - runtime=20
  - slurm_partition=debug
