//! The fused GRU against the op-by-op reference under candle's autograd, and against the
//! equations evaluated by hand.

use super::*;
use crate::gru::{GruInput, GruLayer};
use candle_core::{Device, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn uniform(rng: &mut ChaCha8Rng, shape: &[usize], bound: f32) -> Tensor {
    let n = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

/// Largest |a − b| over the largest |b| (or 1e-3, for all-but-zero gradients).
fn relative_error(a: &Tensor, b: &Tensor) -> f32 {
    assert_eq!(a.dims(), b.dims());
    let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let b = b.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    let scale = b.iter().map(|y| y.abs()).fold(1e-3f32, f32::max);
    diff / scale
}

/// Which steps a case masks.
#[derive(Debug, Clone, Copy)]
enum Masking {
    None,
    /// Valid steps first, then invalid: the windows' valid-length convention.
    Prefix,
    /// Any pattern.
    Random,
}

#[derive(Debug, Clone, Copy)]
struct Case {
    batch: usize,
    steps: usize,
    input: usize,
    hidden: usize,
    masking: Masking,
    constant: bool,
    h0: bool,
}

/// Outputs and the gradients of w_ih, w_hh, b_ih, b_hh, the input and h0 of the loss
/// Σ c ⊙ out for a fixed random c, for one implementation.
fn run_case(case: Case, seed: u64, fused: bool) -> Vec<(&'static str, Tensor)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (b, t, i, h) = (case.batch, case.steps, case.input, case.hidden);
    let bound = 1.5 / (h as f32).sqrt();
    let var =
        |rng: &mut ChaCha8Rng, shape: &[usize], bound: f32| Var::from_tensor(&uniform(rng, shape, bound)).unwrap();
    let w_ih = var(&mut rng, &[3 * h, i], bound);
    let w_hh = var(&mut rng, &[3 * h, h], bound);
    let b_ih = var(&mut rng, &[3 * h], bound);
    let b_hh = var(&mut rng, &[3 * h], bound);
    let x = if case.constant { var(&mut rng, &[b, i], 2.0) } else { var(&mut rng, &[b, t, i], 2.0) };
    let h0 = var(&mut rng, &[b, h], 0.8);
    let mask: Vec<f32> = match case.masking {
        Masking::None => vec![1.0; b * t],
        Masking::Prefix => (0..b)
            .flat_map(|_| {
                let valid = rng.random_range(0..=t);
                (0..t).map(move |s| if s < valid { 1.0 } else { 0.0 })
            })
            .collect(),
        Masking::Random => (0..b * t).map(|_| if rng.random_bool(0.6) { 1.0 } else { 0.0 }).collect(),
    };
    let mask = Tensor::from_vec(mask, (b, t), &Device::Cpu).unwrap();
    let mask = (!matches!(case.masking, Masking::None)).then_some(&mask);
    let c = uniform(&mut rng, &[b, t, h], 1.0);
    let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b_ih, b_hh: &b_hh };
    let input = if case.constant { GruInput::Constant { input: &x, steps: t } } else { GruInput::Sequence(&x) };
    let h0_t = case.h0.then_some(h0.as_tensor());
    // The fused op is time-major: transpose in and out (both differentiable).
    let out = if fused {
        let x_tm = x.transpose(0, 1).unwrap();
        let input = if case.constant { input } else { GruInput::Sequence(&x_tm) };
        let mask_tm = mask.map(|m| m.t().unwrap());
        let rows = layer.run_fused(input, mask_tm.as_ref(), h0_t).unwrap();
        rows.reshape((t, b, h)).unwrap().transpose(0, 1).unwrap()
    } else {
        Tensor::stack(&layer.run(input, mask, h0_t).unwrap(), 1).unwrap()
    };
    let grads = (&out * &c).unwrap().sum_all().unwrap().backward().unwrap();
    let mut result = vec![("out", out.detach())];
    let mut named = vec![("w_ih", &w_ih), ("w_hh", &w_hh), ("b_ih", &b_ih), ("b_hh", &b_hh), ("x", &x)];
    if case.h0 {
        named.push(("h0", &h0));
    }
    for (name, v) in named {
        let g = grads.get(v.as_tensor()).unwrap_or_else(|| panic!("{case:?}: no gradient for {name}"));
        result.push((name, g.clone()));
    }
    result
}

fn assert_same(case: Case, seed: u64, tolerance: f32) -> f32 {
    let fused = run_case(case, seed, true);
    let reference = run_case(case, seed, false);
    let mut worst = 0.0f32;
    for ((name, f), (_, r)) in fused.iter().zip(&reference) {
        let e = relative_error(f, r);
        assert!(e <= tolerance, "{case:?} seed {seed}: {name} differs by {e:e} (relative)");
        worst = worst.max(e);
    }
    worst
}

#[test]
fn outputs_and_every_gradient_equal_the_reference_on_random_cases() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut worst = 0.0f32;
    for k in 0..40 {
        let case = Case {
            batch: rng.random_range(1..=9),
            steps: rng.random_range(1..=20),
            input: rng.random_range(1..=7),
            hidden: rng.random_range(1..=17),
            masking: [Masking::None, Masking::Prefix, Masking::Random][k % 3],
            constant: k % 4 == 1,
            h0: k % 2 == 0,
        };
        worst = worst.max(assert_same(case, k as u64, 1e-5));
    }
    eprintln!("worst relative error over the random cases: {worst:e}");
}

#[test]
fn equal_to_the_reference_at_blocked_matmul_sizes() {
    // Large enough for gemm's blocked, packed kernels (and the rayon path with threads).
    for (k, (batch, hidden, masking, constant)) in
        [(67, 96, Masking::Prefix, false), (128, 64, Masking::None, true), (33, 130, Masking::Random, false)]
            .into_iter()
            .enumerate()
    {
        let case = Case { batch, steps: 20, input: 40, hidden, masking, constant, h0: k != 1 };
        let e = assert_same(case, 100 + k as u64, 1e-5);
        eprintln!("{case:?}: worst relative error {e:e}");
    }
}

#[test]
fn equal_to_the_reference_on_random_larger_batches_and_shapes() {
    // Batches past gemm's register tiles and the element-wise vector width, random masks:
    // the backward pass's whole-sequence products run over T·B rows here.
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut worst = 0.0f32;
    for k in 0..8 {
        let case = Case {
            batch: rng.random_range(10..=150),
            steps: rng.random_range(1..=20),
            input: rng.random_range(1..=40),
            hidden: rng.random_range(1..=48),
            masking: [Masking::None, Masking::Prefix, Masking::Random][k % 3],
            constant: k % 4 == 3,
            h0: k % 2 == 1,
        };
        worst = worst.max(assert_same(case, 500 + k as u64, 1e-5));
    }
    eprintln!("worst relative error over the larger random cases: {worst:e}");
}

/// A random layer of `input` → `hidden` and a time-major input of `steps` × `batch` rows.
fn random_layer(seed: u64, batch: usize, steps: usize, input: usize, hidden: usize) -> ([Tensor; 4], Tensor) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bound = 1.0 / (hidden as f32).sqrt();
    let w = [
        uniform(&mut rng, &[3 * hidden, input], bound),
        uniform(&mut rng, &[3 * hidden, hidden], bound),
        uniform(&mut rng, &[3 * hidden], bound),
        uniform(&mut rng, &[3 * hidden], bound),
    ];
    (w, uniform(&mut rng, &[steps * batch, input], 2.0))
}

fn bits(t: &Tensor) -> Vec<u32> {
    t.flatten_all().unwrap().to_vec1::<f32>().unwrap().into_iter().map(f32::to_bits).collect()
}

#[test]
fn inference_with_prepared_parameters_is_bit_identical_and_equals_the_training_forward() {
    for (seed, (batch, steps, input, hidden)) in
        [(1, 20, 32, 64), (15, 20, 64, 64), (7, 3, 5, 130), (40, 20, 2, 9)].into_iter().enumerate()
    {
        let ([w_ih, w_hh, b_ih, b_hh], x) = random_layer(seed as u64, batch, steps, input, hidden);
        let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b_ih, b_hh: &b_hh };
        let rows = GruInput::Rows { input: &x, steps };
        let plain = gru_sequence(&layer, &rows, None, None).unwrap();
        let prepared = prepare(&layer).unwrap();
        let with = gru_sequence_prepared(&layer, Some(&prepared), &rows, None, None).unwrap();
        assert_eq!(bits(&plain), bits(&with), "batch {batch}: prepared parameters change the bits");
        // The same products and steps as the op that autograd runs (its input projection is
        // one product over all steps, as in inference at these sizes).
        let x_var = Var::from_tensor(&x).unwrap();
        let tracked = GruInput::Rows { input: x_var.as_tensor(), steps };
        let trained = gru_sequence(&layer, &tracked, None, None).unwrap();
        assert_eq!(bits(&plain), bits(&trained), "batch {batch}: inference and training forward differ");
    }
    let ([w_ih, w_hh, b_ih, b_hh], x) = random_layer(9, 4, 2, 3, 5);
    let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b_ih, b_hh: &b_hh };
    let other = prepare(&GruLayer { b_ih: &w_hh, ..layer }).err();
    assert!(other.is_some_and(|e| e.to_string().contains("not one layer")));
    let ([w_ih2, w_hh2, b_ih2, b_hh2], _) = random_layer(9, 4, 2, 3, 6);
    let wrong = prepare(&GruLayer { w_ih: &w_ih2, w_hh: &w_hh2, b_ih: &b_ih2, b_hh: &b_hh2 }).unwrap();
    let err = gru_sequence_prepared(&layer, Some(&wrong), &GruInput::Rows { input: &x, steps: 2 }, None, None);
    assert!(err.unwrap_err().to_string().contains("prepared parameters of sizes (3, 6)"));
}

/// The 1-unit layer of the reference's hand-computed test, with a mask.
fn unit_layer() -> [Var; 4] {
    let d = Device::Cpu;
    [
        Var::from_tensor(&Tensor::new(&[[0.5f32], [-0.3], [0.8]], &d).unwrap()).unwrap(),
        Var::from_tensor(&Tensor::new(&[[0.1f32], [0.2], [-0.4]], &d).unwrap()).unwrap(),
        Var::from_tensor(&Tensor::new(&[0.05f32, -0.1, 0.2], &d).unwrap()).unwrap(),
        Var::from_tensor(&Tensor::new(&[0.0f32, 0.1, -0.05], &d).unwrap()).unwrap(),
    ]
}

/// One GRU step of the unit layer by hand, in f64, with the weights as parameters
/// [w_ir, w_iz, w_in, w_hr, w_hz, w_hn, b_ir, b_iz, b_in, b_hr, b_hz, b_hn].
fn hand_step(p: &[f64; 12], h: f64, x: f64) -> f64 {
    let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
    let r = sig(p[0] * x + p[6] + p[3] * h + p[9]);
    let z = sig(p[1] * x + p[7] + p[4] * h + p[10]);
    let n = (p[2] * x + p[8] + r * (p[5] * h + p[11])).tanh();
    (1.0 - z) * n + z * h
}

const UNIT: [f64; 12] = [0.5, -0.3, 0.8, 0.1, 0.2, -0.4, 0.05, -0.1, 0.2, 0.0, 0.1, -0.05];

#[test]
fn two_steps_match_the_equations_by_hand_and_their_derivatives() {
    let [w_ih, w_hh, b_ih, b_hh] = unit_layer();
    let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b_ih, b_hh: &b_hh };
    let x = Tensor::new(&[[[2.0f32]], [[1.0]]], &Device::Cpu).unwrap(); // T=2, B=1, I=1
    let out = layer.run_fused(GruInput::Sequence(&x), None, None).unwrap();
    let got = out.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let h1 = hand_step(&UNIT, 0.0, 2.0);
    let h2 = hand_step(&UNIT, h1, 1.0);
    assert!((got[0] as f64 - h1).abs() < 1e-6 && (got[1] as f64 - h2).abs() < 1e-6, "{got:?} vs {h1} {h2}");
    // d h2 / d every parameter against central differences of the hand equations (f64).
    let grads = out.narrow(0, 1, 1).unwrap().sum_all().unwrap().backward().unwrap();
    let g = |v: &Var| grads.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let fused: Vec<f32> = [g(&w_ih), g(&w_hh), g(&b_ih), g(&b_hh)].concat();
    for (k, got) in fused.iter().enumerate() {
        let (mut up, mut down) = (UNIT, UNIT);
        up[k] += 1e-6;
        down[k] -= 1e-6;
        let h2 = |p: &[f64; 12]| hand_step(p, hand_step(p, 0.0, 2.0), 1.0);
        let want = (h2(&up) - h2(&down)) / 2e-6;
        assert!((*got as f64 - want).abs() < 1e-5, "parameter {k}: {got} vs {want}");
    }
}

#[test]
fn masked_steps_hold_the_state_and_pass_the_gradient_through() {
    let [w_ih, w_hh, b_ih, b_hh] = unit_layer();
    let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b_ih, b_hh: &b_hh };
    let x = Var::from_tensor(&Tensor::new(&[[[1.0f32]], [[5.0]], [[7.0]]], &Device::Cpu).unwrap()).unwrap();
    let mask = Tensor::new(&[[1.0f32], [0.0], [0.0]], &Device::Cpu).unwrap(); // (T, B)
    let out = layer.run_fused(GruInput::Sequence(&x), Some(&mask), None).unwrap();
    let v = out.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert!((v[0] as f64 - hand_step(&UNIT, 0.0, 1.0)).abs() < 1e-6);
    assert_eq!((v[0], v[1]), (v[1], v[2]));
    let grads = out.narrow(0, 2, 1).unwrap().sum_all().unwrap().backward().unwrap();
    let dx = grads.get(x.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert!(dx[0] != 0.0 && dx[1] == 0.0 && dx[2] == 0.0, "{dx:?}");
}

#[test]
fn bad_shapes_and_dtypes_are_errors() {
    let d = Device::Cpu;
    let zeros = |shape: &[usize]| Tensor::zeros(shape, DType::F32, &d).unwrap();
    let (w_ih, w_hh, b) = (zeros(&[12, 5]), zeros(&[12, 4]), zeros(&[12]));
    let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b, b_hh: &b };
    let x = zeros(&[6, 5]); // T = 2 steps of B = 3 rows
    let rows = |steps| GruInput::Rows { input: &x, steps };
    let err = |r: Result<Tensor>| r.expect_err("must be refused").to_string();
    assert_eq!(gru_sequence(&layer, &rows(2), None, None).unwrap().dims(), &[6, 4]);
    assert!(err(gru_sequence(&layer, &rows(4), None, None)).contains("not 4 steps"));
    assert!(err(gru_sequence(&layer, &rows(0), None, None)).contains("at least one step"));
    let narrow = zeros(&[6, 4]);
    let input = GruInput::Rows { input: &narrow, steps: 2 };
    assert!(err(gru_sequence(&layer, &input, None, None)).contains("w_ih has shape [12, 5], expected [12, 4]"));
    let bad_w_hh = zeros(&[9, 4]);
    let bad = GruLayer { w_hh: &bad_w_hh, ..layer };
    assert!(err(gru_sequence(&bad, &rows(2), None, None)).contains("(3H, H)"));
    let short_b = zeros(&[11]);
    let bad = GruLayer { b_hh: &short_b, ..GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b, b_hh: &b } };
    assert!(err(gru_sequence(&bad, &rows(2), None, None)).contains("b_hh has shape"));
    let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b, b_hh: &b };
    assert!(err(gru_sequence(&layer, &rows(2), None, Some(&zeros(&[3, 2])))).contains("mask has shape"));
    assert!(err(gru_sequence(&layer, &rows(2), Some(&zeros(&[2, 4])), None)).contains("h0 has shape"));
    let x64 = x.to_dtype(DType::F64).unwrap();
    let input = GruInput::Rows { input: &x64, steps: 2 };
    assert!(err(gru_sequence(&layer, &input, None, None)).contains("must be f32"));
    // An empty batch gives empty outputs; a constant input gives T·B rows.
    let empty = zeros(&[0, 5]);
    assert_eq!(
        gru_sequence(&layer, &GruInput::Constant { input: &empty, steps: 3 }, None, None).unwrap().dims(),
        &[0, 4]
    );
    let one = zeros(&[2, 5]);
    assert_eq!(
        gru_sequence(&layer, &GruInput::Constant { input: &one, steps: 3 }, None, None).unwrap().dims(),
        &[6, 4]
    );
}
