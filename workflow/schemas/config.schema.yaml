$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  spectropol workflow configuration (see config/README.md). The one source of the defaults:
  Snakemake (validate(..., set_default=True)) and spectropol.pipeline.config.load_config fill
  every missing key from `default:`; config/config.yaml spells the same values (a test checks).
  Every section rejects unknown keys.
type: object
properties:
  source:
    type: string
    enum: [synthetic, raw, published]
    default: synthetic
    description: where frames come from
  raw_dir:
    type: [string, "null"]
    default: null
    description: raw session root (source=raw)
  published_dir:
    type: [string, "null"]
    default: null
    description: published database root holding Data/ and Misc/ (source=published)
  rig:
    type: object
    default: {}
    description: overrides of the session's rig.yaml (null = take rig.yaml)
    properties:
      left: {type: [string, "null"], enum: [bg, y, null], default: null}
      bit_depth: {type: [integer, "null"], minimum: 8, maximum: 16, default: null}
      layout: {type: [string, object, "null"], default: null}
      checkerboard:
        type: [object, "null"]
        default: null
        properties:
          columns: {type: integer, minimum: 3}
          rows: {type: integer, minimum: 3}
          square_mm: {type: number, exclusiveMinimum: 0}
        required: [columns, rows, square_mm]
        additionalProperties: false
    additionalProperties: false
  synthetic:
    type: object
    default: {}
    properties:
      size: {type: string, enum: [full, small], default: full}
      seed: {type: integer, minimum: 0, default: 2026}
      n_scenes: {type: integer, minimum: 1, maximum: 200, default: 4}
      scene_names:
        type: [array, "null"]
        default: null
        items: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9_]*$"}
      n_dark: {type: integer, minimum: 1, default: 4}
      n_white: {type: integer, minimum: 1, default: 4}
      n_checkerboard: {type: integer, minimum: 4, default: 14}
      illuminant: {type: string, enum: [A, D65], default: A}
      extinction_ratio: {type: number, exclusiveMinimum: 1, default: 200}
      baseline_mm: {type: number, minimum: 20, maximum: 200, default: 80.0}
      vergence_deg: {type: number, minimum: 0, maximum: 8, default: 2.0}
      left: {type: string, enum: [bg, y], default: bg}
    additionalProperties: false
  demosaic:
    type: object
    default: {}
    properties:
      method: {type: string, enum: [eari, bilinear], default: eari}
    additionalProperties: false
  flatfield:
    type: object
    default: {}
    properties:
      white_saturation: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.98}
    additionalProperties: false
  stereo:
    type: object
    default: {}
    properties:
      method: {type: string, enum: [robust, census, sgbm], default: robust}
      min_views: {type: integer, minimum: 3, default: 8}
      max_rms_px: {type: number, exclusiveMinimum: 0, default: 0.5}
      rms_policy: {type: string, enum: [warn, fail], default: warn}
      depth_range_mm:
        type: array
        default: [350.0, 1000.0]
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
    additionalProperties: false
  spectral:
    type: object
    default: {}
    properties:
      method: {type: [string, "null"], enum: [pinv, ridge, wiener, robust, bayes, null], default: null}
      intensity: {type: string, enum: [half_sum, i0_i90], default: half_sum}
      window_px: {type: integer, minimum: 1, maximum: 200, default: 10}
      patches: {type: string, enum: [auto, csv, truth, detect], default: auto}
      exposure:
        description: >-
          chart / white-frame exposure check before M is fitted: report (log and M.zarr attrs),
          correct (also divide each camera's chart intensities by its ratio), off
        type: string
        enum: [report, correct, "off"]
        default: report
      exposure_tolerance: {type: number, exclusiveMinimum: 0, default: 0.05}
      white_reflectance:
        description: >-
          reflectance of the flat-field white target (the exposure check's reference); null: the
          session's rig.yaml `white_reflectance` (the synthetic rig writes its diffuser's), else 1.0
        type: [number, "null"]
        exclusiveMinimum: 0
        maximum: 1
        default: null
      train_chart: {type: string, default: train}
      test_chart: {type: string, default: test}
    additionalProperties: false
  products:
    type: object
    default: {}
    properties:
      intensity: {type: string, enum: [auto, half_sum, i0_i90], default: auto}
      recipe: {type: string, enum: [auto, standard, published], default: auto}
      illuminant:
        type: string
        default: D65
        description: CIE illuminant of the standard colour recipe (colour-science's names)
        enum: [A, B, C, D50, D55, D60, D65, D75, E, FL1, FL2, FL3, FL4, FL5, FL6, FL7, FL8,
               FL9, FL10, FL11, FL12]
      tile_rows: {type: integer, minimum: 16, default: 64}
      min_s0:
        description: >-
          noise floor of S0 (intensity units) at or under which DoLP/AoLP are NaN; auto:
          0.0015 (4 sigma of S1 from the read noise), published mode 0 (S0 > 0)
        default: auto
        oneOf:
          - {type: string, enum: [auto]}
          - {type: number, minimum: 0}
      envi_release:
        description: >-
          the release holds each scene's reflectance as ENVI files (envi/; 722 MB per source
          of a full-size scene, float32); off by default: `spectropol export` writes them
        type: boolean
        default: false
    additionalProperties: false
  storage:
    type: object
    default: {}
    properties:
      keep_camera_cubes:
        description: >-
          keep the per-camera cubes (cubes/<kind>/<name>/<camera>.zarr); false: temporary,
          deleted once their fused cube (and spectral stage) no longer needs them
        type: boolean
        default: false
      reflectance_sources:
        description: >-
          reflectance sources stored in reflectance.zarr as 36-band cubes (I: r = M S0, U:
          r' = M U, D: r_d = M diffuse); the others are M (stored beside them) times the
          stokes.zarr variable, computed on read by spectropol.products.open_reflectance
        type: array
        items:
          type: string
          enum: [I, U, D]
        uniqueItems: true
        default: [I]
      published_reflectance_sources:
        description: >-
          the same for published mode (source published), default none: r = M_s S0 is computed
          on read from the lossless S0, so the products stay float32 values of the recipe and
          about 0.65 x the size of the input TIFFs (a stored r cube alone is 1.05-1.1 x)
        type: array
        items:
          type: string
          enum: [I, U, D]
        uniqueItems: true
        default: []
    additionalProperties: false
required: [source]
additionalProperties: false
