# Default run: a full-size synthetic session simulated by the project (no data needed).
# Override on the command line, e.g.
#   snakemake --config source=raw raw_dir=/data/session1
source: synthetic          # synthetic | raw | published
raw_dir: null              # raw session root (source=raw); see config/README.md
published_dir: null        # downloaded published database (source=published)

rig:                       # overrides of the session's rig.yaml (null = take rig.yaml)
  left: null
  bit_depth: null
  layout: null
  checkerboard: null

synthetic:
  size: full               # full (2448x2048) | small (612x512)
  seed: 2026
  n_scenes: 4
  scene_names: null        # list of names; null = generated names
  n_dark: 4
  n_white: 4
  n_checkerboard: 14
  illuminant: A            # A (halogen) | D65
  extinction_ratio: 200    # polarizer extinction (max/min transmittance)
  baseline_mm: 80.0
  vergence_deg: 2.0
  left: bg

demosaic:
  method: eari             # eari (default) | bilinear

flatfield:
  white_saturation: 0.98   # white pixels above this fraction of full scale are masked

stereo:
  method: robust           # robust (default) | census | sgbm
  min_views: 8
  max_rms_px: 0.5
  rms_policy: warn         # warn | fail
  depth_range_mm: [350.0, 1000.0]

spectral:
  method: null             # null = project default (robust); pinv | ridge | wiener | robust | bayes
  intensity: half_sum      # half_sum = (I0+I45+I90+I135)/2 | i0_i90 = I0+I90
  window_px: 10
  patches: auto            # auto (patches.csv, else truth, else detect) | csv | truth | detect
  exposure: report         # chart vs white exposure check: report | correct | off
  exposure_tolerance: 0.05 # relative deviation of the chart/white exposure ratio that is a mismatch
  white_reflectance: null  # the white target's reflectance; null: rig.yaml's, else 1.0
  train_chart: train
  test_chart: test

products:
  intensity: auto          # auto (published: i0_i90, else as M was fitted) | half_sum | i0_i90
  recipe: auto             # auto (published mode: published, else standard) | standard | published
  illuminant: D65
  tile_rows: 64            # rows per tile and per zarr chunk row
  min_s0: auto             # auto (published: 0, else 0.0015 = 4 read-noise sigmas of S1) | number
  envi_release: false      # true: the release also holds each scene's reflectance as ENVI (envi/)

storage:
  keep_camera_cubes: false # true: keep the per-camera cubes (default: temporary, deleted after fusion)
  reflectance_sources: [I] # stored as 36-band cubes; the others (U, D) = M x stokes.zarr on read
  published_reflectance_sources: [] # published mode: none stored (r = M_s x the lossless S0 on read)
