# spectropol's workflow lives in workflow/Snakefile (the Snakemake workflow catalog layout);
# this root Snakefile keeps `snakemake` and `snakemake -s Snakefile` working from the repository.


include: "workflow/Snakefile"
