//! The integration-test binary: one module per topic, sharing the helpers in `util`.

// Helpers: temporary directories, running the binary.
mod util;

// Recipes: strict parsing, one-line errors naming file and key, exit codes.
mod recipe;

// Lens design: tracer against exact answers, optimiser, `metafab design`.
mod design;

// RCWA solver against exact answers.
mod rcwa;

// PDK build: materials, determinism, the committed libraries.
mod pdk;

// Layout: GDS encoder, symmetric = flat, post polygons, golden file, KLayout read-back.
mod layout;

// The GDSII format: reader robustness, mutation stress, an independent encoder.
mod gds;

// Stray light through the aperture face's clear areas: the mark windows listed with their
// light, the kerf marks leaving only the stop.
mod straylight;

// Verification from the GDS as written: design rules and phase error on broken masks.
mod verify;

// Back-simulation: propagation against exact answers, ideal lens, the stage end to end.
mod backsim;

// Sharded back-simulation: three shards merged are the unsharded run byte for byte; merge's
// refusals; `--shard` validation; the Slurm script's task arithmetic.
mod shard;

// A point source at a finite object distance: the spherical wave, the defocus it costs against
// the closed form, `backsim --object-distance-mm`, the render's choice of bank.
mod distance;

// The Eq. 1 image simulator against exact answers on synthetic PSF banks.
mod render;

// Restoration against exact answers: Wiener (noiseless inverse, MMSE), Richardson-Lucy (flux,
// likelihood, discrepancy stop).
mod restore;

// One PDK for every command: resolution order, the recipe's library in every report, a copied
// binary with the built-in PDK.
mod resolve;

// Hostile masks: a corpus of small files and KLayout edits of a real layout, each bounded in
// time, memory and report size.
mod hostile;

// `metafab run` against tampered outputs, killed runs and a second process on the folder.
mod run_trust;

// MTF regression: exact differences per curve, interpolation, missing cases.
mod regress;

// Image-quality metrics: SSIM against scikit-image, CIEDE2000 against Sharma et al. (2005),
// PSNR, Michelson contrast and patch colour error against closed forms.
mod restore_metrics;

// The restorers' forward model and the restorers end to end on a synthetic bank.
mod restore_model;

// `metafab render` then `metafab restore` (classical and learned) on the command line, and
// their refusals.
mod restore_cli;

// The learned restorer's data: Eq. 2 on the renderer, batches against the noiseless render,
// the frame set's trust.
mod learned;

// MTF from a slanted edge (ISO 12233 e-SFR) against a Gaussian blur's closed form, and from a
// Siemens star against sinusoidal and unblurred stars.
mod restore_mtf;

// The process model and the digital twin: the library as fabricated, the burred aperture.
mod twin;

// Fabrication tolerance: zero error is the nominal, the Monte Carlo reproducible, a bias of the
// library's step makes each post its neighbour.
mod tolerance;

// The datasheet: report.html from `metafab run` and `metafab report`, opened in headless
// Chromium (no console error, every image loaded, a screenshot), the check failing on planted
// faults.
mod report;
