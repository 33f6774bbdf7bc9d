# semantic_mapper_node: defaults of every declared parameter (see docs/semantics.md).
# Distances in m, windows and sizes in cells. Priors, epsilon and k are probabilities.
semantic_mapper_node:
  ros__parameters:
    # ---- inputs and outputs
    # frame of the activity layers, the road prior and the outputs
    map_frame: 'map'
    # map_server YAML of the road surface (road = free); empty: subscribe road_prior/grid
    road_map_yaml: ''
    # road_links.yaml with the spline control points of the road links
    road_links_yaml: ''
    # if set, every result is also written here (PGM + YAML per layer, PNG)
    save_directory: ''
    # pixels per cell of the saved PNG picture [1 .. 16]
    picture_pixels_per_cell: 2
    # height of the entrance/exit cylinders, m [0.01 .. 20.0]
    marker_height: 1.0
    # range of the sensor whose view makes the exposure, m; 0: no exposure (localization/pose is not used) [0.0 .. 1000.0]
    exposure_sensor_range: 0.0
    # minimum range of that sensor, m [0.0 .. 1000.0]
    exposure_sensor_min_range: 0.0
    # horizontal field of view of that sensor, degrees [1.0 .. 360.0]
    exposure_sensor_fov_deg: 360.0
    # that sensor's position ahead of base_link, m [-100.0 .. 100.0]
    exposure_sensor_x: 0.0
    # ---- pedestrian intensity (paper IV-A.1)
    # l: side of the local window of the intensity, cells [1 .. 1001]
    intensity_window: 21
    # local window: 'across' (l cells across the cell's walking direction) or 'square' (the paper's l x l)
    intensity_local: 'across'
    # N_exp: expected distinct-track count on a path cell; <= 0: from the map's counts (docs/semantics.md) [0.0 .. 10000.0]
    expected_count: 3.0
    # ---- path MRF (paper IV-A.2)
    # path MRF class parameters: 'em' (EM on the observed cells) or 'fixed'
    path_params: 'em'
    # fixed mean intensity of path cells (path_params 'fixed', or EM fallback) [0.0 .. 1.0]
    path_mean: 0.6
    # fixed standard deviation of path-cell intensity [0.0001 .. 1.0]
    path_std: 0.25
    # fixed mean intensity of non-path cells [0.0 .. 1.0]
    nonpath_mean: 0.0
    # fixed standard deviation of non-path intensity [0.0001 .. 1.0]
    nonpath_std: 0.05
    # floor of the EM standard deviations [0.0001 .. 0.5]
    path_min_std: 0.03
    # beta: Potts weight of the path MRF [0.0 .. 100.0]
    path_beta: 1.0
    # MRF neighbourhood: 4 or 8 (diagonals weigh beta/sqrt 2)
    mrf_connectivity: 4
    # integer capacity units per energy unit of the min cut (precision 0.5/scale) [1.0 .. 100000000.0]
    mrf_scale: 1000000.0
    # Gibbs sweeps estimating the path_probability marginals of the path MRF; 0: the per-cell Gaussian posterior [0 .. 100000]
    path_marginal_sweeps: 100
    # seed of the Gibbs sampler [0 .. 2147483647]
    path_marginal_seed: 0
    # ---- entrance/exit naive Bayes and GMM objects (paper IV-B.2)
    # p(EE): class prior of entrance/exit [0.0001 .. 0.9999]
    ee_prior: 0.15
    # epsilon: p(non-path | EE) [0.0 .. 0.5]
    ee_epsilon: 0.01
    # k_ee = p(path | non-EE); <= 0: path area / road area [-1.0 .. 0.9999]
    ee_k: -1.0
    # EE_r: entrance/exit cells lie within this distance of the road boundary, m [0.1 .. 50.0]
    ee_radius: 2.0
    # cells with p(EE | F) above this are entrance/exit cells [0.0 .. 1.0]
    ee_threshold: 0.5
    # largest number of GMM components tried for EE objects [1 .. 200]
    ee_max_components: 40
    # EE objects with fewer cells are dropped [1 .. 100000]
    ee_min_cells: 4
    # EE fragments closer than this share one mixture fit, m; 0: one mixture over the whole map [0.0 .. 1000.0]
    ee_group_distance: 5.0
    # GMM components whose centres are closer than this are one entrance/exit object, m; 0: never merge [0.0 .. 100.0]
    ee_merge_distance: 2.0
    # seed of the GMM initialisation [0 .. 2147483647]
    ee_random_seed: 0
    # entrance/exit direction feature against the nearest road 'link' (paper) or road 'boundary'
    ee_direction_reference: 'boundary'
    # ---- crossing naive Bayes + MRF (paper IV-B.3)
    # p(CR): class prior of crossing [0.0001 .. 0.9999]
    cr_prior: 0.1
    # epsilon: p(non-path | CR) [0.0 .. 0.5]
    cr_epsilon: 0.01
    # k_cr = p(path | non-CR); <= 0: path area / road area [-1.0 .. 0.9999]
    cr_k: -1.0
    # std of (sum of distances to the two nearest EE objects - their expected sum across the road), m;
    # <= 0: from the objects' measured spreads (docs/semantics.md) [-1.0 .. 50.0]
    cr_sigma: 0.0
    # the non-crossing density of that excess is 1/span, m; <= 0: twice the local road width [-1.0 .. 1000.0]
    cr_span: 0.0
    # beta: Potts weight of the crossing MRF [0.0 .. 100.0]
    cr_beta: 1.0
    # crossing fragments smaller than this are removed; 0: keep all [0 .. 1000000]
    cr_min_fragment_cells: 0
    # ---- sidewalk naive Bayes + MRF (paper IV-B.4)
    # p(SW): class prior of sidewalk [0.0001 .. 0.9999]
    sw_prior: 0.3
    # epsilon: p(non-path | SW) [0.0 .. 0.5]
    sw_epsilon: 0.01
    # k_sw = p(path | non-SW); <= 0: path area / road area [-1.0 .. 0.9999]
    sw_k: -1.0
    # SW_r: sidewalk cells lie within this distance of the road boundary, m; <= 0: per cell from the
    # measured walking band and the local road width (docs/semantics.md) [-1.0 .. 50.0]
    sw_radius: 0.0
    # beta: Potts weight of the sidewalk MRF [0.0 .. 100.0]
    sw_beta: 1.0
    # sidewalk fragments smaller than this are removed; 0: keep all [0 .. 1000000]
    sw_min_fragment_cells: 0
    # sidewalk direction feature against the nearest road 'link' (paper) or road 'boundary'
    sw_direction_reference: 'link'
