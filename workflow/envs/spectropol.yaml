# Software environment of every rule (used with `snakemake --sdm conda`): Python and the
# spectropol package of this repository with its dependencies (see pyproject.toml).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
