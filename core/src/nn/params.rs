//! Flat access to a module's float parameters and their gradients, in visiting order.
//!
//! zoo's optimiser works on these flat host vectors: one fused pass per step, a global gradient
//! norm across every parameter (as `torch.nn.utils.clip_grad_norm_`), and checkpoints that are
//! plain arrays independent of the backend.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Gradients, Tensor, TensorData};
use rayon::prelude::*;

/// Every float parameter of a module, flattened, in visiting order.
pub type FlatParams = Vec<Vec<f32>>;

struct Collect<'a> {
    grads: Option<&'a Gradients>,
    out: FlatParams,
}

impl ModuleVisitor for Collect<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        let n = t.shape().num_elements();
        let v = match self.grads {
            None => t.into_data().try_to_vec::<f32>().expect("f32 parameter"),
            Some(g) => match t.grad(g) {
                Some(g) => g.into_data().try_to_vec::<f32>().expect("f32 gradient"),
                None => vec![0.0; n],
            },
        };
        self.out.push(v);
    }
}

/// The module's parameters as host vectors.
#[must_use]
pub fn params_of<M: Module>(module: &M) -> FlatParams {
    let mut c = Collect {
        grads: None,
        out: Vec::new(),
    };
    module.visit(&mut c);
    c.out
}

/// The gradients of the module's parameters in `grads` (zeros where a parameter has none).
#[must_use]
pub fn grads_of<M: Module>(module: &M, grads: &Gradients) -> FlatParams {
    let mut c = Collect {
        grads: Some(grads),
        out: Vec::new(),
    };
    module.visit(&mut c);
    c.out
}

struct Load<'a> {
    values: &'a [Vec<f32>],
    next: usize,
    error: Option<String>,
}

impl ModuleMapper for Load<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let i = self.next;
        self.next += 1;
        let Some(v) = self.values.get(i) else {
            self.error
                .get_or_insert_with(|| format!("parameter {i} missing"));
            return param;
        };
        let values = v.clone();
        let error = &mut self.error;
        param.map(|t| {
            let shape = t.shape();
            if shape.num_elements() != values.len() {
                error.get_or_insert_with(|| {
                    format!(
                        "parameter {i}: expected {} values, got {}",
                        shape.num_elements(),
                        values.len()
                    )
                });
                return t;
            }
            let device = t.device();
            let autodiff = t.is_autodiff();
            let fresh = Tensor::<D>::from_data(TensorData::new(values, shape), &device);
            if autodiff {
                fresh.require_grad()
            } else {
                fresh
            }
        })
    }
}

/// Replaces the module's parameters with `values` (same order and sizes as [`params_of`]).
pub fn load_params<M: Module>(module: M, values: &[Vec<f32>]) -> Result<M, String> {
    let mut l = Load {
        values,
        next: 0,
        error: None,
    };
    let m = module.map(&mut l);
    if let Some(e) = l.error {
        return Err(e);
    }
    if l.next != values.len() {
        return Err(format!(
            "expected {} parameters, got {}",
            l.next,
            values.len()
        ));
    }
    Ok(m)
}

/// The global L2 norm over every vector.
#[must_use]
pub fn global_norm(v: &FlatParams) -> f32 {
    // Fixed blocks of each tensor summed on rayon's pool, eight independent lanes per block, the
    // blocks' sums then added in order: the order depends on the shapes only, not on the threads.
    let block_sum = |b: &[f32]| {
        let mut lanes = [0.0f64; 8];
        let mut it = b.chunks_exact(8);
        for c in &mut it {
            for (l, g) in lanes.iter_mut().zip(c) {
                *l += f64::from(*g) * f64::from(*g);
            }
        }
        let tail: f64 = it
            .remainder()
            .iter()
            .map(|g| f64::from(*g) * f64::from(*g))
            .sum();
        lanes.iter().sum::<f64>() + tail
    };
    let sums: Vec<f64> = v
        .iter()
        .flat_map(|x| x.chunks(NORM_BLOCK))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(block_sum)
        .collect();
    sums.iter().sum::<f64>().sqrt() as f32
}

/// Elements per parallel block of [`global_norm`].
const NORM_BLOCK: usize = 16_384;
