$schema: "https://json-schema.org/draft/2020-12/schema"
description: spectropol workflow configuration (see config/README.md)
type: object
properties:
  source:
    type: string
    enum: [synthetic, raw, published]
    description: where frames come from
  raw_dir:
    type: [string, "null"]
    description: raw session root (source=raw)
  published_dir:
    type: [string, "null"]
    description: published database root holding Data/ and Misc/ (source=published)
  rig:
    type: object
    properties:
      left: {type: [string, "null"], enum: [bg, y, null]}
      bit_depth: {type: [integer, "null"], minimum: 8, maximum: 16}
      layout: {type: [string, object, "null"]}
      checkerboard:
        type: [object, "null"]
        properties:
          columns: {type: integer, minimum: 3}
          rows: {type: integer, minimum: 3}
          square_mm: {type: number, exclusiveMinimum: 0}
        required: [columns, rows, square_mm]
    additionalProperties: false
  synthetic:
    type: object
    properties:
      size: {type: string, enum: [full, small]}
      seed: {type: integer, minimum: 0}
      n_scenes: {type: integer, minimum: 1, maximum: 200}
      scene_names:
        type: [array, "null"]
        items: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9_]*$"}
      n_dark: {type: integer, minimum: 1}
      n_white: {type: integer, minimum: 1}
      n_checkerboard: {type: integer, minimum: 4}
      illuminant: {type: string, enum: [A, D65]}
      extinction_ratio: {type: number, exclusiveMinimum: 1}
      baseline_mm: {type: number, minimum: 20, maximum: 200}
      vergence_deg: {type: number, minimum: 0, maximum: 8}
      left: {type: string, enum: [bg, y]}
    additionalProperties: true
  demosaic:
    type: object
    properties:
      method: {type: string, enum: [eari, bilinear]}
    additionalProperties: true
  flatfield:
    type: object
    properties:
      white_saturation: {type: number, exclusiveMinimum: 0, maximum: 1}
    additionalProperties: true
  stereo:
    type: object
    properties:
      method: {type: string, enum: [robust, sgbm]}
      min_views: {type: integer, minimum: 3}
      max_rms_px: {type: number, exclusiveMinimum: 0}
      rms_policy: {type: string, enum: [warn, fail]}
      depth_range_mm:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
    additionalProperties: true
  spectral:
    type: object
    properties:
      method: {type: [string, "null"], enum: [pinv, ridge, wiener, null]}
      intensity: {type: string, enum: [half_sum, i0_i90]}
      window_px: {type: integer, minimum: 1, maximum: 200}
      patches: {type: string, enum: [auto, csv, truth, detect]}
      train_chart: {type: string}
      test_chart: {type: string}
    additionalProperties: true
  products:
    type: object
    properties:
      intensity: {type: string, enum: [auto, half_sum, i0_i90]}
      recipe: {type: string, enum: [auto, standard, published]}
      illuminant: {type: string}
      tile_rows: {type: integer, minimum: 16}
      min_s0:
        description: >-
          noise floor of S0 (intensity units) at or under which DoLP/AoLP are NaN; auto:
          0.0015 (4 sigma of S1 from the read noise), published mode 0 (S0 > 0)
        oneOf:
          - {type: string, enum: [auto]}
          - {type: number, minimum: 0}
    additionalProperties: true
required: [source]
additionalProperties: false
