# report stage: figures for `snakemake --report report.html` that no other stage draws.


rule flatfield_figure:
    input:
        str(RESULTS.flatfield("{camera}")),
    output:
        report(
            str(RESULTS.flatfield_figure("{camera}")),
            caption="../report/flatfield.rst",
            category="Flat-field masters",
        ),
    log:
        "results/logs/flatfield_figure/{camera}.log",
    benchmark:
        "results/benchmarks/flatfield_figure/{camera}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("flatfield_figure"),
        runtime=lambda wc: runtime_min("flatfield_figure"),
    script:
        "../scripts/flatfield_figure.py"


REPORT_TARGETS = list(CALIBRATE_TARGETS) + list(PRODUCT_TARGETS)
if PLAN.source != "published":
    REPORT_TARGETS += expand(rules.flatfield_figure.output[0], camera=CAMERAS)


rule report:
    input:
        REPORT_TARGETS,
