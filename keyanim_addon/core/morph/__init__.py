"""Image morphing (course section 1): cross-dissolve, Beier-Neely feature morphs and Smythe's two-pass mesh warp,
vectorised over pixels.

Modules:
- ``adaptive``: The Beier-Neely field computed exactly on a node grid and interpolated where that is accurate.
  Public: check_tolerance, cubic_weights, near_cells, estimate_error, AdaptiveField.
- ``frames``: Image morphing (course section 1): cross-dissolve, feature and mesh warps, whole sequences. Public:
  Kinegraph, MorphSpec, parse_spec, spec_to_json, cross_dissolve, frame_times, match_images, warp_pair,
  check_blend_space, morph_frame, unit_blocks, near_unit_blocks, sequence_weights, morph_sequence, source_coords.
- ``light``: sRGB decode and encode for the linear-light morph, through interpolated lookup tables in blocks.
  Public: BitTable, transform_block, unit_opaque, block_encoder, convert, decode_image, encode_image.
- ``lines``: Beier-Neely feature-based warping (SIGGRAPH 1992), vectorised in float32 numpy. Public: FieldParams,
  check_lines, check_line_pair, FieldPlan, field_coords, subsample_offsets, feature_warp_many, ExactField,
  band_field, block_rows, feature_warp, feature_source_coords, feature_source_coords_many.
- ``mesh``: Smythe's two-pass mesh warp (ILM 1990), as the course describes it, vectorised in numpy. Public:
  pchip_slopes, pchip_eval, GridSplines, check_mesh, check_mesh_pair, scanline_knots, column_knots, pass_maps_x,
  pass_maps_y, block_rows, mesh_warp, mesh_dissolve, mesh_source_coords.
- ``sample``: Image sampling for the morphs: pixel conversion, bilinear lookups and 1D area resampling. Public:
  shared_pool, worker_pool, for_blocks, check_border, to_float_image, premultiply, unpremultiply, Scratch,
  FrameArrays (FRAME_ARRAYS), check_out, bilinear, box_taps, gather_taps, resample_rows, resample_planes, resize.
"""
