//! The generalisation experiment on a small instance: the selected model, fitted on wiping data
//! alone, is a tool-frame task-space member, and driven under a held-out surface from held-out
//! start poses it follows the true policy's tool path.

use nullspace::experiments::generalise::{run_generalise, GeneraliseOptions, SELECTED};
use nullspace::experiments::memo::Memo;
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
    let r = run_generalise(&opts, &Quiet, &Memo::default()).unwrap();
    let row = r.row(SELECTED).unwrap();
    assert_eq!((row.rollouts, r.rollouts.len(), r.rows.len()), (2, 3, 3));
    // the targets: within 5 mm of the true path on average, radius within 10 %
    assert!(row.finished == 2 && row.wiping == 2, "{row:?}");
    assert!(row.path_mean_mm.mean < 5.0 && row.radius_error.mean < 0.1, "{row:?}");
    assert!(row.ncpe.mean < 1e-2, "{row:?}");
    assert!(r.selected[0].contains("task:J=tool"), "{:?}", r.selected);
}

#[test]
fn after_table_3_3_generalise_reuses_its_fits_and_reports_the_same() {
    use nullspace::experiments::tables::{run_table, Table, TableSize};
    let opts = GeneraliseOptions { trials: 1, seed: 2, poses: 8, steps: 40, test_poses: 2, ..Default::default() };
    let alone = run_generalise(&opts, &Quiet, &Memo::default()).unwrap();
    let memo = Memo::default();
    let size = TableSize { poses: Some(8), steps: Some(40), test_poses: Some(2) };
    run_table(Table::T33, 1, 2, &size, &Quiet, &memo).unwrap();
    // the fields, the LWCC and LWCP fits, the family's models (built once for both
    // objectives), the LWCC and LWCP selections
    assert_eq!(memo.len(), 6);
    let shared = run_generalise(&opts, &Quiet, &memo).unwrap();
    assert_eq!(memo.len(), 6, "generalise computed something table-3.3 had not");
    assert_eq!(shared.rows, alone.rows);
    assert_eq!(shared.selected, alone.selected);
}
