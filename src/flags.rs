//! The checks of numeric flags, as clap value parsers: a bad value is refused while the
//! command line is parsed, with one line naming the flag (see [`print_parse_error`]).

use std::process::ExitCode;

use clap::error::{ContextKind, ContextValue, ErrorKind};

/// A float that is finite and ≥ 0: noise σ, simulated seconds.
pub fn finite_non_negative(text: &str) -> Result<f64, String> {
    let value = number(text)?;
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err("expected a finite number ≥ 0".into())
    }
}

/// A float that is finite and > 0: budgets, lengths, focal lengths, learning rates.
pub fn finite_positive(text: &str) -> Result<f64, String> {
    let value = number(text)?;
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err("expected a finite number > 0".into())
    }
}

/// A count of at least 1: episodes, jobs, steps, images, batch sizes.
pub fn at_least_one(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("expected at least 1".into()),
        Ok(count) => Ok(count),
        Err(_) => Err("expected a whole number ≥ 1".into()),
    }
}

fn number(text: &str) -> Result<f64, String> {
    text.trim()
        .parse()
        .map_err(|_| "expected a number".to_string())
}

/// Prints a command-line error and gives its exit code: help and version as clap prints them,
/// a refused value as one line naming the flag (clap's first line, without its tip), and any
/// other mistake (an unknown flag, a missing argument) as clap prints it, with its usage.
pub fn print_parse_error(error: &clap::Error) -> ExitCode {
    match error.kind() {
        ErrorKind::InvalidValue => {
            eprintln!("{}", invalid_value_line(error));
            ExitCode::from(2)
        }
        ErrorKind::ValueValidation | ErrorKind::InvalidUtf8 => {
            let text = error.to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: invalid value"));
            ExitCode::from(2)
        }
        _ => {
            // Help and version go to stdout with code 0; printing to a closed pipe has
            // nothing left to report to.
            if error.print().is_err() {
                return ExitCode::from(2);
            }
            ExitCode::from(u8::try_from(error.exit_code()).unwrap_or(2))
        }
    }
}

/// A value outside a flag's names as one line: `error: --masks drawn: expected predicted or gt`.
fn invalid_value_line(error: &clap::Error) -> String {
    let text = |kind| match error.get(kind) {
        Some(ContextValue::String(s)) => Some(s.clone()),
        _ => None,
    };
    let flag = text(ContextKind::InvalidArg).unwrap_or_default();
    // clap names the argument with its value placeholder: `--masks <MASKS>`.
    let flag = flag.split_whitespace().next().unwrap_or_default();
    let value = text(ContextKind::InvalidValue).unwrap_or_default();
    let valid = match error.get(ContextKind::ValidValue) {
        Some(ContextValue::Strings(names)) => match names.split_last() {
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
            None => String::new(),
        },
        _ => String::new(),
    };
    format!("error: {flag} {value}: expected {valid}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_refuse_non_finite_negative_and_junk() {
        for bad in ["NaN", "inf", "-inf", "-0.1", "x", ""] {
            assert!(finite_non_negative(bad).is_err(), "{bad}");
            assert!(finite_positive(bad).is_err(), "{bad}");
        }
        assert_eq!(finite_non_negative("0"), Ok(0.0));
        assert!(finite_positive("0").is_err());
        assert_eq!(finite_positive(" 2.5 "), Ok(2.5));
    }

    #[test]
    fn counts_refuse_zero_and_negatives() {
        for bad in ["0", "-1", "1.5", "many"] {
            assert!(at_least_one(bad).is_err(), "{bad}");
        }
        assert_eq!(at_least_one("3"), Ok(3));
    }
}
