# spectropol: from raw CPFA frames (or the published database) to Stokes, reflectance and sRGB.
# Default: a full-size synthetic session.  See README.md and config/README.md.


configfile: f"{workflow.basedir}/config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/preprocess.smk"
include: "workflow/rules/stereo.smk"
include: "workflow/rules/spectral.smk"
include: "workflow/rules/products.smk"
include: "workflow/rules/viewer.smk"
include: "workflow/rules/depth.smk"
include: "workflow/rules/publish.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        all_targets(),
        REPORT_TARGETS,


rule calibrate:
    input:
        CALIBRATE_TARGETS,


rule products:
    input:
        PRODUCT_TARGETS,
