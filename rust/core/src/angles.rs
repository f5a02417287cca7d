//! Angles as surveyors write them: decimal degrees, gon (400 to the full
//! circle) and degrees-minutes-seconds text, each read to degrees
//! exactly once, at the edge (an observation's `hz_deg`, `hz_gon` or
//! `hz_dms`).
//!
//! D-M-S text is `D-M-S` (GNU Gama's form, `59-59-59.628`), `D M S`, or with
//! the signs `D°M'S"` (also `′` and `″`), an optional leading sign for the
//! whole angle; degrees and minutes whole numbers, minutes below 60,
//! seconds below 60. Anything else is refused with what was expected.

/// Degrees of `gon` gon.
pub fn gon_to_deg(gon: f64) -> f64 {
    gon * 0.9
}

/// The angle of D-M-S `text`, degrees, or what is wrong with it.
pub fn dms_to_deg(text: &str) -> Result<f64, String> {
    let bad = |why: &str| {
        Err(format!(
            "'{text}' is not a d-m-s angle ({why}; expected degrees, minutes and seconds as \
             59-59-59.628, 59 59 59.628 or 59°59'59.628\")"
        ))
    };
    let t = text.trim();
    let (sign, t) = match t.strip_prefix('-') {
        Some(rest) => (-1.0, rest),
        None => (1.0, t.strip_prefix('+').unwrap_or(t)),
    };
    let symbols = |c: char| matches!(c, '°' | '\'' | '′' | '"' | '″');
    let parts: Vec<&str> = if t.contains(symbols) {
        // D° M' S": each part ends at its sign, the seconds' sign optional.
        let t = t.trim_end_matches(['"', '″']);
        t.split(['°', '\'', '′']).map(str::trim).collect()
    } else if t.contains('-') {
        t.split('-').collect()
    } else {
        t.split_whitespace().collect()
    };
    let [d, m, s] = parts[..] else {
        return bad("three parts needed");
    };
    let digits = |p: &str, point: bool| {
        !p.is_empty()
            && p.chars().all(|c| c.is_ascii_digit() || (point && c == '.'))
            && p.matches('.').count() <= 1
            && p != "."
    };
    if !digits(d, false) || !digits(m, false) {
        return bad("degrees and minutes are whole numbers");
    }
    if !digits(s, true) {
        return bad("seconds are a number");
    }
    let (d, m, s): (f64, f64, f64) = (
        d.parse().expect("digits"),
        m.parse().expect("digits"),
        s.parse().expect("digits"),
    );
    if m >= 60.0 {
        return bad("minutes must be below 60");
    }
    if s >= 60.0 {
        return bad("seconds must be from 0 to below 60");
    }
    Ok(sign * (d + m / 60.0 + s / 3600.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gon_and_dms_read_as_degrees() {
        assert_eq!(gon_to_deg(400.0), 360.0);
        assert_eq!(gon_to_deg(100.0), 90.0);
        // GNU Gama's d-m-s form (its test networks' angles).
        let a = 59.0 + 59.0 / 60.0 + 59.628 / 3600.0;
        for text in [
            "59-59-59.628",
            "59 59 59.628",
            "59°59'59.628\"",
            " 59°59′59.628″ ",
        ] {
            assert_eq!(dms_to_deg(text), Ok(a), "{text}");
        }
        assert_eq!(dms_to_deg("-0-30-00"), Ok(-0.5));
        assert_eq!(
            dms_to_deg("359-59-59.9999"),
            Ok(359.0 + 59.0 / 60.0 + 59.9999 / 3600.0)
        );
    }

    #[test]
    fn malformed_dms_is_refused_with_the_reason() {
        for (text, why) in [
            ("59-60-00", "minutes must be below 60"),
            ("59-59-60", "seconds must be from 0"),
            ("59.5-10-00", "whole numbers"),
            ("59-10", "three parts"),
            ("59-10-20-30", "three parts"),
            ("59-10-x", "seconds are a number"),
            ("", "three parts"),
            ("59--10-5", "three parts"),
            ("59-10-+5", "seconds are a number"),
            ("59-10-1e1", "seconds are a number"),
            ("59°10'", "seconds are a number"),
        ] {
            let e = dms_to_deg(text).unwrap_err();
            assert!(
                e.contains(why) && e.contains(&format!("'{text}'")),
                "{text}: {e}"
            );
        }
    }
}
