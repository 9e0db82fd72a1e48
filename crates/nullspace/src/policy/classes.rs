//! The registry of policy model classes linear in their parameters (docs/methods.md §4.4,
//! docs/policy.md "Adding a model class"): one [`ModelClass`] entry per class. The spec parser
//! ([`super::ParametricSpec`]), the policy file ([`super::Policy`]) and `--model auto`'s family
//! ([`super::select::family`], in this order) read it; none of them names a class.

use super::model_class::ModelClass;
use super::{additive, global_rbf, polynomial, task_space};

/// Every class, in family order.
const CLASSES: &[ModelClass] = &[global_rbf::CLASS, task_space::CLASS, additive::CLASS, polynomial::CLASS];

/// Every registered model class, in the order of `--model auto`'s family.
///
/// ```
/// use nullspace::policy::{classes::classes, ParametricSpec};
/// let tags: Vec<&str> = classes().iter().map(|c| c.name).collect();
/// assert_eq!(tags, ["global-rbf", "task-space", "additive", "polynomial"]);
/// // a spec goes to the class whose prefix it starts with, and prints canonically
/// let spec: ParametricSpec = " poly:2".parse().unwrap();
/// assert_eq!(spec.to_string(), "poly:2");
/// let e = "spline:3".parse::<ParametricSpec>().unwrap_err().to_string();
/// assert!(e.contains("expected local, rbf:K[,w=W], task:J=...,y=...,v=..., additive:K[,diag], poly:D or auto"), "{e}");
/// ```
pub fn classes() -> &'static [ModelClass] {
    CLASSES
}

/// The class whose tag is `name`.
pub fn by_name(name: &str) -> Option<&'static ModelClass> {
    CLASSES.iter().find(|c| c.name == name)
}

/// The class whose spec prefix `spec` starts with.
pub fn by_spec(spec: &str) -> Option<&'static ModelClass> {
    CLASSES.iter().find(|c| spec.starts_with(c.prefix))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_prefixes_are_unique() {
        for (i, a) in CLASSES.iter().enumerate() {
            for b in &CLASSES[i + 1..] {
                assert_ne!(a.name, b.name);
                assert!(!a.prefix.starts_with(b.prefix) && !b.prefix.starts_with(a.prefix), "{a:?} {b:?}");
            }
            assert!(a.syntax.starts_with(a.prefix) && a.name != "local-linear");
            assert!(!["local", "auto"].iter().any(|w| w.starts_with(a.prefix)), "{a:?}");
        }
    }
}
