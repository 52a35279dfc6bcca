//! A small tree-ensemble classifier (random forest: averaged leaf class distributions) read
//! from a JSON weight file. Training happens offline (scripts/train_*.py, scikit-learn); only
//! evaluation lives here, so the package needs no learning library at run time.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

pub const FORMAT: &str = "kinetrack-tree-ensemble";

/// One binary decision tree in flat arrays (scikit-learn's layout): node `i` tests
/// `x[feature[i]] <= threshold[i]` and goes `left[i]` if true, else `right[i]`; a leaf has
/// `left[i] == -1` and holds the class distribution `value[i]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Tree {
    pub feature: Vec<i32>,
    pub threshold: Vec<f64>,
    pub left: Vec<i32>,
    pub right: Vec<i32>,
    pub value: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TreeEnsemble {
    pub format: String,
    pub feature_names: Vec<String>,
    /// Class labels in the order of each leaf distribution.
    pub classes: Vec<i64>,
    pub trees: Vec<Tree>,
    /// Anything the training script records (data, CV results); ignored by evaluation.
    #[serde(default)]
    pub metadata: serde_json::Value,
}

impl TreeEnsemble {
    pub fn from_json(text: &str) -> Result<Self> {
        let m: TreeEnsemble = serde_json::from_str(text).map_err(|e| {
            Error::format(format!("model file is not a {FORMAT} JSON document: {e}"))
        })?;
        m.validate()?;
        Ok(m)
    }

    /// Structural checks once at load, so evaluation can index without bounds surprises.
    pub fn validate(&self) -> Result<()> {
        if self.format != FORMAT {
            return Err(Error::format(format!(
                "model format is {:?}, expected {FORMAT:?}",
                self.format
            )));
        }
        let (k, c) = (self.feature_names.len(), self.classes.len());
        if self.trees.is_empty() || c == 0 {
            return Err(Error::format("model has no trees or no classes"));
        }
        for (ti, t) in self.trees.iter().enumerate() {
            let n = t.feature.len();
            if n == 0
                || t.threshold.len() != n
                || t.left.len() != n
                || t.right.len() != n
                || t.value.len() != n
            {
                return Err(Error::format(format!(
                    "tree {ti}: node arrays differ in length"
                )));
            }
            for i in 0..n {
                if t.left[i] < 0 {
                    if t.value[i].len() != c {
                        return Err(Error::format(format!(
                            "tree {ti} leaf {i}: {} values for {c} classes",
                            t.value[i].len()
                        )));
                    }
                } else {
                    let ok = (t.feature[i] as usize) < k
                        && t.feature[i] >= 0
                        && (t.left[i] as usize) < n
                        && (t.right[i] as usize) < n
                        && t.left[i] as usize > i
                        && t.right[i] as usize > i;
                    if !ok {
                        return Err(Error::format(format!(
                            "tree {ti} node {i}: bad feature or child index"
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    pub fn n_features(&self) -> usize {
        self.feature_names.len()
    }

    /// Class probabilities for one feature vector (mean over trees of the leaf distributions).
    pub fn predict_proba(&self, x: &[f64]) -> Result<Vec<f64>> {
        if x.len() != self.n_features() {
            return Err(Error::shape(format!(
                "model expects {} features, got {}",
                self.n_features(),
                x.len()
            )));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::value(format!(
                "feature {} ({}) is not finite",
                i, self.feature_names[i]
            )));
        }
        let mut p = vec![0.0; self.classes.len()];
        for t in &self.trees {
            let mut i = 0usize;
            while t.left[i] >= 0 {
                // Children always follow their parent (checked in validate), so this ends.
                i = if x[t.feature[i] as usize] <= t.threshold[i] {
                    t.left[i]
                } else {
                    t.right[i]
                } as usize;
            }
            let leaf = &t.value[i];
            let s: f64 = leaf.iter().sum();
            let s = if s > 0.0 { s } else { 1.0 };
            for (pc, v) in p.iter_mut().zip(leaf) {
                *pc += v / s;
            }
        }
        let n = self.trees.len() as f64;
        p.iter_mut().for_each(|v| *v /= n);
        Ok(p)
    }

    /// Index into `classes` of the most probable class (first on ties).
    pub fn argmax(p: &[f64]) -> usize {
        let mut best = 0;
        for (i, v) in p.iter().enumerate() {
            if *v > p[best] {
                best = i;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stump() -> TreeEnsemble {
        // x0 <= 1.5 → class 0 (3:1), else class 1 (0:2).
        let t = Tree {
            feature: vec![0, -2, -2],
            threshold: vec![1.5, -2.0, -2.0],
            left: vec![1, -1, -1],
            right: vec![2, -1, -1],
            value: vec![vec![3.0, 2.0], vec![3.0, 1.0], vec![0.0, 2.0]],
        };
        TreeEnsemble {
            format: FORMAT.into(),
            feature_names: vec!["a".into()],
            classes: vec![0, 1],
            trees: vec![t],
            metadata: serde_json::Value::Null,
        }
    }

    #[test]
    fn stump_probabilities() {
        let m = stump();
        assert_eq!(m.predict_proba(&[1.0]).unwrap(), vec![0.75, 0.25]);
        assert_eq!(m.predict_proba(&[2.0]).unwrap(), vec![0.0, 1.0]);
        assert!(m.predict_proba(&[1.0, 2.0]).is_err());
        assert!(m.predict_proba(&[f64::NAN]).is_err());
    }

    #[test]
    fn rejects_cycles_and_bad_format() {
        let mut m = stump();
        m.trees[0].left[0] = 0;
        assert!(m.validate().is_err());
        let text = serde_json::to_string(&stump())
            .unwrap()
            .replace(FORMAT, "other");
        assert!(TreeEnsemble::from_json(&text).is_err());
    }
}
