# A 28-scene synthetic session, one scene per published scene name:
#   snakemake --configfile config/database28.yaml
synthetic:
  n_scenes: 28
  scene_names:
    - mini_balls
    - plastic_bottle
    - metallic_bottle
    - candies
    - chart_b
    - chart_r
    - chart_w
    - cisors
    - colorchecker
    - cutter
    - electronic
    - inkwell
    - painting_1
    - painting_2
    - pens
    - plastic_1
    - plier
    - polarizer
    - resin_balls
    - screwdriver
    - tape
    - toy_1
    - toy_2
    - toy_3
    - vernier
    - wood_1
    - wood_2
    - wood_3
