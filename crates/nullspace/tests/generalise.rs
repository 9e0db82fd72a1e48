//! The generalisation experiment on a small instance: the selected model, fitted on wiping data
//! alone, is a tool-frame task-space member, and driven under a held-out surface from held-out
//! start poses it follows the true policy's tool path.

use nullspace::experiments::generalise::{run_generalise, GeneraliseOptions, SELECTED};
use nullspace::experiments::tables::Quiet;

#[test]
fn the_selected_model_wipes_a_held_out_surface_from_held_out_poses() {
    let opts = GeneraliseOptions {
        trials: 1,
        poses: 10,
        steps: 100,
        surfaces: 5,
        test_poses: 2,
        local: true,
        ..Default::default()
    };
    let r = run_generalise(&opts, &Quiet).unwrap();
    let row = r.row(SELECTED).unwrap();
    assert_eq!((row.rollouts, r.rollouts.len(), r.rows.len()), (2, 3, 3));
    // the targets: within 5 mm of the true path on average, radius within 10 %
    assert!(row.finished == 2 && row.wiping == 2, "{row:?}");
    assert!(row.path_mean_mm.mean < 5.0 && row.radius_error.mean < 0.1, "{row:?}");
    assert!(row.ncpe.mean < 1e-2, "{row:?}");
    assert!(r.selected[0].contains("task:J=tool"), "{:?}", r.selected);
}
