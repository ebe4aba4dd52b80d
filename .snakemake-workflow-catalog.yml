usage:
  mandatory-flags:
    desc: >-
      The default run needs no data: it simulates a full-size synthetic session. For a real raw
      session pass --config source=raw raw_dir=/path/to/session; for the published database
      --config source=published published_dir=/path/to/database (see config/README.md).
    flags: "--cores 2"
  software-stack-deployment:
    conda: true
  report: true
