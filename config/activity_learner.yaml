# activity_learner_node: defaults of every declared parameter (see docs/activity.md).
activity_learner_node:
  ros__parameters:
    # frame of the completed tracks and of the activity layers (read-only)
    map_frame: 'map'
    # map_server YAML whose geometry the layers use; empty: width/height/... below (read-only)
    road_map_yaml: ''
    # cell size when road_map_yaml is empty (0.5: about the width of one walking person), m [0.05 .. 10.0] (read-only)
    resolution: 0.5
    # x of the grid corner when road_map_yaml is empty, m [-10000000.0 .. 10000000.0] (read-only)
    origin_x: 0.0
    # y of the grid corner when road_map_yaml is empty, m [-10000000.0 .. 10000000.0] (read-only)
    origin_y: 0.0
    # grid columns when road_map_yaml is empty; 0: fit the tracks [0 .. 100000] (read-only)
    width: 0
    # grid rows when road_map_yaml is empty; 0: fit the tracks [0 .. 100000] (read-only)
    height: 0
    # margin around the tracks of an automatic grid (10: five initial GP length scales, beyond the observed cells, about one length scale from the tracks), m [0.0 .. 1000.0]
    auto_margin: 10.0
    # aggregation store (SQLite) read once at start; empty: only the topic (read-only)
    store_path: ''
    # no learning before this many distinct tracks [1 .. 10000000]
    min_tracks: 5
    # relearn when this many new distinct tracks have arrived [1 .. 10000000]
    min_new_tracks: 20
    # relearn this often (wall time) if any new track arrived; 0: never, s [0.0 .. 86400.0]
    relearn_period: 60.0
    # classification: fewer observations is noisy [1 .. 100000]
    min_points: 5
    # classification: shorter is noisy, s [0.0 .. 3600.0]
    min_duration: 3.0
    # classification: a faster step is implausible, m/s [0.1 .. 100.0]
    max_plausible_speed: 3.0
    # classification: more implausible steps is noisy [0.0 .. 1.0]
    max_implausible_fraction: 0.1
    # classification: static needs a net displacement at most this, m [0.0 .. 100.0]
    static_max_displacement: 1.0
    # classification: static needs a median speed at most this, m/s [0.0 .. 10.0]
    static_max_median_speed: 0.3
    # classification: static needs at least this, s [0.0 .. 3600.0]
    static_min_duration: 5.0
    # classification: moving needs a net displacement at least this, m [0.0 .. 1000.0]
    moving_min_displacement: 2.0
    # classification: moving needs a median speed at least this, m/s [0.0 .. 10.0]
    moving_min_median_speed: 0.3
    # classification: moving needs net / path length at least this [0.0 .. 1.0]
    moving_min_straightness: 0.5
    # classification: moving needs a heading change rate at most this, rad/s [0.0 .. 100.0]
    max_heading_change_rate: 1.5
    # classification: moving needs a speed IQR at most this, m/s [0.0 .. 100.0]
    max_speed_iqr: 1.0
    # classification: headings below this speed are ignored, m/s [0.0 .. 10.0]
    heading_min_speed: 0.3
    # clustering: the constant c of sim = (1 - 2 dtheta/pi) / (d + c), m [0.001 .. 1000.0]
    distance_const: 1.0
    # GP: initial length scale, m [0.05 .. 1000.0]
    gp_length_scale_init: 2.0
    # GP: smallest length scale, m [0.01 .. 1000.0]
    gp_length_scale_min: 0.25
    # GP: largest length scale, m [0.05 .. 10000.0]
    gp_length_scale_max: 50.0
    # GP: subsample of the hyperparameter objective [10 .. 1000000]
    gp_max_hyper_points: 3000
    # GP: block size of the composite likelihood [10 .. 10000]
    gp_hyper_block_size: 600
    # GP: extra optimiser starts [0 .. 100]
    gp_n_restarts: 0
    # GP: variance tile side, length scales [0.5 .. 100.0]
    gp_tile_size: 4.0
    # GP: data margin of a variance tile, length scales [0.0 .. 20.0]
    gp_variance_margin: 4.0
    # GP: lattice nodes per length scale of the mean solve [0.5 .. 8.0]
    gp_mean_density: 2.0
    # GP: inducing nodes per length scale of variance tiles [0.5 .. 8.0]
    gp_variance_density: 1.5
    # a cell is observed when every GP variance is below this x its prior [1e-06 .. 1.0]
    observed_var_ratio: 0.5
    # threads or worker processes that learn and predict the three GPs [1 .. 64]
    n_jobs: 2
    # where the GPs run: 'processes' (worker processes, in parallel and off the nodes' interpreter lock) or 'threads' (of this process) (read-only)
    gp_backend: processes
    # BLAS threads while learning; 0: library default [0 .. 256]
    blas_threads: 1
    # seed of the GP subsampling and restarts [0 .. 2147483647]
    random_seed: 0
    # speed shown as 100 in activity/speed_grid, m/s [0.01 .. 100.0]
    display_max_speed: 2.0
    # distance between direction arrows, m [0.05 .. 1000.0]
    arrow_spacing: 2.0
    # arrow length per m/s of mean speed, s [0.01 .. 100.0]
    arrow_length_per_speed: 1.0
    # largest number of direction arrows [1 .. 1000000]
    max_arrows: 5000
