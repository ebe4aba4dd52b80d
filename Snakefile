# spectropol: the workflow lives in workflow/Snakefile (the Snakemake catalog layout); this file
# includes it so that `snakemake` and `-s Snakefile` keep working from the repository root.


include: "workflow/Snakefile"


# an included file's `default_target:` is reset when its include returns (Snakemake 9), so the
# root names it again: without this, a bare `snakemake` and `--report`'s rule graph see no target
workflow.default_target = "all"
