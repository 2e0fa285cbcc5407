//! Values across the boundary: `.arm` [`Value`]s to Rhai `Dynamic`s and back.
//! Numbers enter Rhai as floats (so `n / 2` means what it means in `.arm`);
//! Rhai integers and floats come back as numbers. Lists are arrays, maps are
//! object maps, nil is `()`. Anything else Rhai can hold (function pointers,
//! ranges, …) cannot cross, and non-finite numbers are refused.

use crate::compile::rhai::sandbox::{
    MAX_ARRAY_SIZE, MAX_MAP_SIZE, MAX_STRING_SIZE, MAX_VALUE_DEPTH,
};
use crate::value::Value;
use rhai::Dynamic;
use std::rc::Rc;

/// A `.arm` value as a Rhai value.
pub fn to_dynamic(v: &Value) -> Dynamic {
    match v {
        Value::Nil => Dynamic::UNIT,
        Value::Num(n) => Dynamic::from_float(*n),
        Value::Bool(b) => Dynamic::from_bool(*b),
        Value::Str(s) => Dynamic::from(rhai::ImmutableString::from(&**s)),
        Value::List(l) => Dynamic::from_array(l.iter().map(to_dynamic).collect()),
        Value::Map(m) => Dynamic::from_map(
            m.iter()
                .map(|(k, v)| (k.as_ref().into(), to_dynamic(v)))
                .collect(),
        ),
    }
}

/// A Rhai value as a `.arm` value, or why it cannot be one. The sandbox's
/// size limits hold here too: Rhai does not re-count every change (a map
/// grown by `m[k] = v` is not), so nothing larger reaches `.arm`.
pub fn from_dynamic(d: &Dynamic) -> Result<Value, String> {
    let mut sizes = Sizes::default();
    from_dynamic_at(d, 0, &mut sizes)
}

/// Array elements and map properties seen so far in one value.
#[derive(Default)]
struct Sizes {
    elements: usize,
    properties: usize,
}

fn from_dynamic_at(d: &Dynamic, depth: usize, sizes: &mut Sizes) -> Result<Value, String> {
    if depth > MAX_VALUE_DEPTH {
        return Err(format!(
            "it nests arrays or maps deeper than {MAX_VALUE_DEPTH} levels"
        ));
    }
    if d.is_shared() {
        return from_dynamic_at(&d.flatten_clone(), depth, sizes);
    }
    if d.is_unit() {
        return Ok(Value::Nil);
    }
    if let Ok(b) = d.as_bool() {
        return Ok(Value::Bool(b));
    }
    if let Ok(i) = d.as_int() {
        return Ok(Value::Num(i as f64));
    }
    if let Ok(f) = d.as_float() {
        if !f.is_finite() {
            return Err(format!("it is {f}; `.arm` numbers are finite"));
        }
        return Ok(Value::Num(f));
    }
    if let Ok(c) = d.as_char() {
        return Ok(Value::Str(Rc::from(c.to_string().as_str())));
    }
    if d.is_string() {
        let s = d.clone().into_immutable_string().unwrap_or_default();
        if s.len() > MAX_STRING_SIZE {
            return Err(format!(
                "a string of {} bytes is longer than the limit, {MAX_STRING_SIZE}",
                s.len()
            ));
        }
        return Ok(Value::Str(Rc::from(s.as_str())));
    }
    if d.is_array() {
        let a = d.read_lock::<rhai::Array>();
        let mut out = Vec::new();
        for x in a.iter().flat_map(|a| a.iter()) {
            sizes.elements += 1;
            if sizes.elements > MAX_ARRAY_SIZE {
                return Err(format!(
                    "it holds more than {MAX_ARRAY_SIZE} array elements, the limit"
                ));
            }
            out.push(from_dynamic_at(x, depth + 1, sizes)?);
        }
        return Ok(Value::list(out));
    }
    if d.is_map() {
        let m = d.read_lock::<rhai::Map>();
        let mut out = Vec::new();
        for (k, x) in m.iter().flat_map(|m| m.iter()) {
            sizes.properties += 1;
            if sizes.properties > MAX_MAP_SIZE {
                return Err(format!(
                    "it holds more than {MAX_MAP_SIZE} map properties, the limit"
                ));
            }
            out.push((
                crate::value::Key::Owned(k.to_string()),
                from_dynamic_at(x, depth + 1, sizes)?,
            ));
        }
        // `Map`'s collect sorts them (a key given twice keeps its last value).
        return Ok(Value::Map(Rc::new(out.into_iter().collect())));
    }
    Err(format!(
        "it is a Rhai `{}`, which `.arm` has no value for",
        d.type_name()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip() {
        let v = Value::map([
            ("n", Value::Num(2.5)),
            ("b", Value::Bool(true)),
            ("s", Value::Str(Rc::from("hi"))),
            ("nil", Value::Nil),
            (
                "l",
                Value::list(vec![Value::Num(1.0), Value::list(vec![Value::Num(-3.0)])]),
            ),
        ]);
        assert_eq!(from_dynamic(&to_dynamic(&v)), Ok(v));
    }

    #[test]
    fn integers_become_numbers_and_odd_types_are_refused() {
        assert_eq!(from_dynamic(&Dynamic::from_int(7)), Ok(Value::Num(7.0)));
        assert!(from_dynamic(&Dynamic::from_float(f64::NAN)).is_err());
        let fp = Dynamic::from(rhai::FnPtr::new("f").unwrap_or_else(|_| unreachable!()));
        let e = from_dynamic(&fp).unwrap_err();
        assert!(e.contains("Fn"), "{e}");
    }

    #[test]
    fn deep_nesting_is_refused() {
        let mut d = Dynamic::from_int(1);
        for _ in 0..40 {
            d = Dynamic::from_array(vec![d]);
        }
        assert!(from_dynamic(&d).unwrap_err().contains("deeper"));
    }
}
