# spectropol: from raw CPFA frames (or the published database) to Stokes, reflectance and sRGB.
# Default: a full-size synthetic session.  See README.md and config/README.md.


configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"


rule all:
    default_target: True
    input:
        all_targets(),
