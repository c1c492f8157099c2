//! The fields of a `JointState` (CDR or JSON) by name: its stamp, and an element of
//! `position`, `velocity` or `effort` by index or by joint name.

use super::cdr::JointState;
use crate::replay::source::listed;

/// The arrays of a `JointState`, one value per joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Array {
    Position,
    Velocity,
    Effort,
}

impl Array {
    pub(super) const ALL: [Array; 3] = [Array::Position, Array::Velocity, Array::Effort];

    pub(super) fn name(self) -> &'static str {
        match self {
            Array::Position => "position",
            Array::Velocity => "velocity",
            Array::Effort => "effort",
        }
    }

    pub(super) fn of(self, js: &JointState) -> &[f64] {
        match self {
            Array::Position => &js.position,
            Array::Velocity => &js.velocity,
            Array::Effort => &js.effort,
        }
    }
}

/// A `JointState` field.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum JointField {
    Stamp,
    Sec,
    Nanosec,
    Index(Array, usize),
    Name(Array, String),
}

/// A `JointState` field by its name (`header.stamp`, `position.<joint>`, `effort[2]`…).
pub(super) fn joint_field(name: &str) -> Option<JointField> {
    match name {
        "header.stamp" => return Some(JointField::Stamp),
        "header.stamp.sec" => return Some(JointField::Sec),
        "header.stamp.nanosec" => return Some(JointField::Nanosec),
        _ => {}
    }
    Array::ALL.into_iter().find_map(|array| {
        let rest = name.strip_prefix(array.name())?;
        if let Some(joint) = rest.strip_prefix('.') {
            return (!joint.is_empty()).then(|| JointField::Name(array, joint.to_owned()));
        }
        let index = rest.strip_prefix('[')?.strip_suffix(']')?.parse().ok()?;
        Some(JointField::Index(array, index))
    })
}

/// The value of `field` in `js`; why there is none.
pub(super) fn joint_value(js: &JointState, field: &JointField) -> Result<f64, String> {
    let (array, k) = match field {
        JointField::Stamp => return Ok(f64::from(js.sec) + f64::from(js.nanosec) / 1e9),
        JointField::Sec => return Ok(f64::from(js.sec)),
        JointField::Nanosec => return Ok(f64::from(js.nanosec)),
        JointField::Index(array, k) => (*array, *k),
        JointField::Name(array, joint) => {
            let k = js
                .name
                .iter()
                .position(|n| n == joint)
                .ok_or_else(|| no_joint(joint, js.name.iter().map(String::as_str)))?;
            (*array, k)
        }
    };
    let values = array.of(js);
    values.get(k).copied().ok_or_else(|| {
        format!(
            "missing (`{}` has {} values, no element {k})",
            array.name(),
            values.len()
        )
    })
}

/// Why a joint has no value: not in `names`.
pub(super) fn no_joint<'a>(joint: &str, names: impl Iterator<Item = &'a str>) -> String {
    format!("missing (no joint `{joint}` in `name`: {})", listed(names))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_fields() {
        assert_eq!(joint_field("header.stamp"), Some(JointField::Stamp));
        assert_eq!(
            joint_field("effort[2]"),
            Some(JointField::Index(Array::Effort, 2))
        );
        assert_eq!(
            joint_field("position.arm.j1"),
            Some(JointField::Name(Array::Position, "arm.j1".into()))
        );
        assert_eq!(joint_field("positions.x"), None);
        assert_eq!(joint_field("name[0]"), None);
    }
}
