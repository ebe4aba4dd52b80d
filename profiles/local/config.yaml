# Snakemake 9 profile: run on this machine.
#   snakemake --profile profiles/local --configfile config/small.yaml
cores: 2                   # numpy/OpenCV threads of each job follow its rule's threads:
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
