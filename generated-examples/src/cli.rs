//! Value parsers the binaries share: each command-line value is checked
//! against the range it may take, and a value outside it is refused with an
//! error that names the range (clap prints it with the option).

/// A whole number in `min..=max`, for a `usize` option.
pub fn count(min: usize, max: usize) -> impl Fn(&str) -> Result<usize, String> + Clone + Send + Sync + 'static {
    move |s| {
        let v: usize = s.trim().parse().map_err(|e| format!("{e}: give a whole number in {min}..={max}"))?;
        if (min..=max).contains(&v) {
            Ok(v)
        } else {
            Err(format!("{v} is out of range: give a whole number in {min}..={max}"))
        }
    }
}

/// A finite value in `(0, max]`.
pub fn positive_up_to(max: f64) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s| {
        let v: f64 = s.trim().parse().map_err(|e| format!("{e}: give a value in (0, {max}]"))?;
        if v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(format!("{v} is out of range: give a value in (0, {max}]"))
        }
    }
}

/// A probability, in [0, 1].
pub fn probability(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{e}"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not a probability: give a value in [0, 1]"))
    }
}

/// A finite value, at least 0.
pub fn nonnegative(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} is out of range: give a finite value of at least 0"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_their_range_are_refused_with_the_range() {
        let steps = count(1, 100);
        assert_eq!(steps("1"), Ok(1));
        assert_eq!(steps("100"), Ok(100));
        assert!(steps("0").unwrap_err().contains("1..=100"));
        assert!(steps("101").unwrap_err().contains("1..=100"));
        assert!(steps("-3").is_err() && steps("2.5").is_err());
        let tol = positive_up_to(0.1);
        assert_eq!(tol("1e-8"), Ok(1e-8));
        assert!(tol("0").is_err() && tol("10").unwrap_err().contains("(0, 0.1]") && tol("NaN").is_err() && tol("inf").is_err());
        assert_eq!(probability("0.3"), Ok(0.3));
        assert!(probability("1.5").is_err() && probability("NaN").is_err());
        assert_eq!(nonnegative("0"), Ok(0.0));
        assert!(nonnegative("-5").is_err() && nonnegative("inf").is_err());
    }
}
