# report stage: what `snakemake --report report.html` embeds: the flat-field figures no other
# stage draws, thumbnails of every figure and the metrics page (spectropol.tools.report).


rule flatfield_figure:
    input:
        str(RESULTS.flatfield("{camera}")),
    output:
        str(RESULTS.flatfield_figure("{camera}")),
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


# The report embeds JPEG thumbnails (spectropol.tools.report.write_thumbnail, <= 640 px wide) of
# the figures; the full-size PNGs stay in results/.  One job per scene and one for calibration
# (few jobs: each costs a Python start), each output with its report category and caption.
THUMBS = str(RESULTS.root / "report" / "thumbnails")
SPECTRAL_FIGURES = (
    "spectra_train",
    "spectra_test",
    "metrics_train",
    "metrics_test",
    "channels",
)
# Requests: the small build's benchmark files (max_rss < 200 MB, seconds per job).
THUMB_RESOURCES = {"mem_mb": 500, "runtime": 2}


rule report_thumbnails_scene:
    input:
        srgb=SCENE_FILES["srgb"],
        dolp=SCENE_FILES["dolp"],
        aolp=SCENE_FILES["aolp"],
        preview=SCENE_FILES["preview"],
        disparity=(
            []
            if PLAN.source == "published"
            else str(RESULTS.disparity_preview("scenes", "{scene}"))
        ),
    output:
        srgb=report(
            f"{THUMBS}/products/{{scene}}/srgb.jpg",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        dolp=report(
            f"{THUMBS}/products/{{scene}}/dolp.jpg",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        aolp=report(
            f"{THUMBS}/products/{{scene}}/aolp.jpg",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        preview=report(
            f"{THUMBS}/products/{{scene}}/preview.jpg",
            caption="../report/scene.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
        disparity=(
            []
            if PLAN.source == "published"
            else report(
                f"{THUMBS}/cubes/scenes/{{scene}}_disparity.jpg",
                caption="../report/disparity.rst",
                category="Disparity maps",
                subcategory="scenes",
            )
        ),
    log:
        "results/logs/report_thumbnails_scene/{scene}.log",
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        **THUMB_RESOURCES,
    script:
        "../scripts/report_thumbnails.py"


CHARTS = [TRAIN_CHART, TEST_CHART]


rule report_thumbnails_calibration:
    input:
        stereo=str(RESULTS.stereo_errors),
        flatfield=expand(rules.flatfield_figure.output[0], camera=CAMERAS),
        spectral=expand(f"{SPECTRAL}/{{figure}}.png", figure=SPECTRAL_FIGURES),
        charts=[str(RESULTS.disparity_preview("charts", c)) for c in CHARTS],
    output:
        stereo=report(
            f"{THUMBS}/stereo_errors.jpg",
            caption="../report/stereo_errors.rst",
            category="Stereo calibration",
        ),
        flatfield=[
            report(
                f"{THUMBS}/flatfield/{cam}.jpg",
                caption="../report/flatfield.rst",
                category="Flat-field masters",
            )
            for cam in CAMERAS
        ],
        spectral=[
            report(
                f"{THUMBS}/spectral/{figure}.jpg",
                caption="../report/spectral.rst",
                category="Spectral calibration",
            )
            for figure in SPECTRAL_FIGURES
        ],
        charts=[
            report(
                f"{THUMBS}/cubes/charts/{c}_disparity.jpg",
                caption="../report/disparity.rst",
                category="Disparity maps",
                subcategory="charts",
            )
            for c in CHARTS
        ],
    log:
        "results/logs/report_thumbnails_calibration.log",
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        **THUMB_RESOURCES,
    script:
        "../scripts/report_thumbnails.py"


rule report_metrics:
    input:
        stereo=[] if PLAN.source == "published" else STEREO_JSON,
        spectral=[] if PLAN.source == "published" else f"{SPECTRAL}/metrics.csv",
        stokes=expand(SCENE_FILES["stokes"], scene=PLAN.scenes),
    output:
        report(
            str(RESULTS.root / "report" / "metrics.html"),
            caption="../report/metrics.rst",
            category="Metrics",
        ),
    log:
        "results/logs/report_metrics.log",
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        **THUMB_RESOURCES,
    params:
        results=root_param(0, "report/metrics.html"),
        scenes=PLAN.scenes,
    script:
        "../scripts/report_metrics.py"


REPORT_TARGETS = list(CALIBRATE_TARGETS) + list(PRODUCT_TARGETS)
REPORT_TARGETS += rules.report_metrics.output
REPORT_TARGETS += expand(rules.report_thumbnails_scene.output, scene=PLAN.scenes)
if PLAN.source != "published":
    REPORT_TARGETS += expand(rules.flatfield_figure.output[0], camera=CAMERAS)
    REPORT_TARGETS += rules.report_thumbnails_calibration.output


rule report:
    input:
        REPORT_TARGETS,
