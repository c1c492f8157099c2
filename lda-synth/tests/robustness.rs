//! Model files mutated at random never make loading, evaluation or synthesis panic: every
//! outcome is an observer, a report of why there is none, or a typed input error.

mod common;

use common::{servo_path, Lcg};
use lda_synth::{synthesize_all, Model, Tolerances};
use serde_json::Value;

/// Replacements for one value of the file: wrong types, bad expressions, extreme numbers.
fn replacement(rng: &mut Lcg) -> Value {
    let pool: [Value; 16] = [
        Value::from(0.0),
        Value::from(-1.0),
        Value::from(1e300),
        Value::from(1e-300),
        Value::from("0"),
        Value::from("a_g*2"),
        Value::from("1/0"),
        Value::from("sqrt(-1)"),
        Value::from("((("),
        Value::from("M_E"),
        Value::from("sign(a_m_dot)*H"),
        Value::from(""),
        Value::from(true),
        Value::Null,
        Value::Array(vec![]),
        Value::Array(vec![Value::from(1.0), Value::from("x")]),
    ];
    pool[rng.below(pool.len())].clone()
}

/// Visit every value of the tree and replace the `target`-th one.
fn mutate(v: &mut Value, target: usize, seen: &mut usize, new: &Value) {
    if *seen == target {
        *v = new.clone();
    }
    *seen += 1;
    match v {
        Value::Array(items) => items.iter_mut().for_each(|x| mutate(x, target, seen, new)),
        Value::Object(map) => map.values_mut().for_each(|x| mutate(x, target, seen, new)),
        _ => {}
    }
}

fn count(v: &Value) -> usize {
    1 + match v {
        Value::Array(items) => items.iter().map(count).sum(),
        Value::Object(map) => map.values().map(count).sum(),
        _ => 0,
    }
}

#[test]
fn random_mutations_give_errors_or_observers_never_panics() {
    let text = std::fs::read_to_string(servo_path()).expect("servo.json");
    let base: Value = serde_json::from_str(&text).expect("servo.json is JSON");
    let total = count(&base);
    let mut rng = Lcg(0x5eed);
    let (mut errors, mut loaded) = (0, 0);
    for case in 0..600 {
        let mut doc = base.clone();
        for _ in 0..1 + rng.below(3) {
            let new = replacement(&mut rng);
            mutate(&mut doc, rng.below(total), &mut 0, &new);
        }
        let name = format!("case{case}.json");
        match Model::from_json_str(&doc.to_string(), &name) {
            Err(e) => {
                errors += 1;
                assert!(e.to_string().starts_with(&name), "{e}");
            }
            Ok(model) => match model.evaluate(&model.default_point()) {
                Err(e) => {
                    errors += 1;
                    assert!(e.to_string().starts_with(&name), "{e}");
                }
                Ok(ev) => {
                    loaded += 1;
                    assert_eq!(
                        synthesize_all(&model, &ev, &Tolerances::default()).len(),
                        model.faults.len()
                    );
                }
            },
        }
    }
    // The mutations must exercise both paths, or the test proves nothing.
    assert!(
        errors > 100 && loaded > 50,
        "errors {errors}, loaded {loaded}"
    );
}
