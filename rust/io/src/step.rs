//! ISO 10303-21 (STEP) text: reals as the standard writes them, to the
//! last bit of their double, and a block of entities written once per copy
//! (the light STEP's ellipsoids: tens of thousands of copies of one solid,
//! a million coordinates, which Python formats at a microsecond each).

use std::fmt::Write;

/// `x` as an ISO 10303-21 real (10303-21:2016, 6.4.3: digits, a decimal
/// point, an optional upper-case exponent): the shortest decimal that
/// reads back as the same double (ryu). Finite values only.
pub fn real(out: &mut String, x: f64) {
    let mut buffer = ryu::Buffer::new();
    let text = buffer.format_finite(x);
    let (mantissa, exponent) = match text.find('e') {
        Some(k) => (&text[..k], Some(&text[k + 1..])),
        None => (text, None),
    };
    out.push_str(mantissa);
    if !mantissa.contains('.') {
        out.push('.');
    }
    if let Some(exponent) = exponent {
        out.push('E');
        out.push_str(exponent);
    }
}

/// What fills a slot of a block, for copy k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Slot {
    /// An entity number: the copy's first number plus this offset.
    Number(u64),
    /// A real: column c of the copy's row of reals.
    Real(usize),
    /// The copy's name (already a STEP string's content, apostrophes doubled).
    Name,
}

/// A block of text with slots: `pieces[0] slot[0] pieces[1] ... pieces[n]`.
#[derive(Clone, Debug)]
pub struct Block {
    pub pieces: Vec<String>,
    pub slots: Vec<Slot>,
}

/// Why a block cannot be written.
#[derive(Debug, PartialEq)]
pub struct BlockError(pub String);

impl Block {
    /// The block written once per copy, the copies one after another each
    /// ending in a newline: copy k's numbers from `first + k * size`, its
    /// reals row k of `reals` (`columns` a row), its name `names[k]`.
    pub fn copies(
        &self,
        first: u64,
        size: u64,
        reals: &[f64],
        columns: usize,
        names: &[&str],
    ) -> Result<String, BlockError> {
        if self.pieces.len() != self.slots.len() + 1 {
            return Err(BlockError(format!(
                "{} pieces for {} slots",
                self.pieces.len(),
                self.slots.len()
            )));
        }
        if reals.len() != columns * names.len() {
            return Err(BlockError(format!(
                "{} reals for {} copies of {columns}",
                reals.len(),
                names.len()
            )));
        }
        if let Some(Slot::Real(c)) = self
            .slots
            .iter()
            .find(|s| matches!(s, Slot::Real(c) if *c >= columns))
        {
            return Err(BlockError(format!("column {c} of {columns}")));
        }
        if let Some(x) = reals.iter().find(|x| !x.is_finite()) {
            return Err(BlockError(format!("a coordinate is {x}")));
        }
        let literal: usize = self.pieces.iter().map(String::len).sum();
        let mut out = String::with_capacity(names.len() * (literal + 16 * self.slots.len() + 1));
        for (k, name) in names.iter().enumerate() {
            let row = &reals[k * columns..(k + 1) * columns];
            let base = first + k as u64 * size;
            for (piece, slot) in self.pieces.iter().zip(&self.slots) {
                out.push_str(piece);
                match *slot {
                    Slot::Number(offset) => {
                        let _ = write!(out, "{}", base + offset);
                    }
                    Slot::Real(c) => real(&mut out, row[c]),
                    Slot::Name => out.push_str(name),
                }
            }
            out.push_str(&self.pieces[self.slots.len()]);
            out.push('\n');
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn real_of(x: f64) -> String {
        let mut out = String::new();
        real(&mut out, x);
        out
    }

    #[test]
    fn reals_read_back_to_the_bit_in_the_standards_form() {
        for (x, text) in [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (100.0, "100.0"),
            (1e-5, "0.00001"),
            (1e-7, "1.E-7"),
            (-2.5e20, "-2.5E20"),
            (1234.5678, "1234.5678"),
            (0.1 + 0.2, "0.30000000000000004"),
        ] {
            assert_eq!(real_of(x), text);
        }
        // Every form read back (as a reader does: the exponent's E, a bare '.').
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..10_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = f64::from_bits(state);
            if x.is_finite() {
                let text = real_of(x);
                assert!(text.contains('.') && !text.contains('e'), "{text}");
                let back: f64 = text.replace(".E", "E").parse().unwrap();
                assert_eq!(back.to_bits(), x.to_bits(), "{text}");
            }
        }
    }

    #[test]
    fn copies_fill_numbers_reals_and_names() {
        let block = Block {
            pieces: [
                "#",
                "=CARTESIAN_POINT('",
                "',(",
                ",",
                "));\n#",
                "=X(#",
                ");",
            ]
            .map(String::from)
            .to_vec(),
            slots: vec![
                Slot::Number(0),
                Slot::Name,
                Slot::Real(0),
                Slot::Real(1),
                Slot::Number(1),
                Slot::Number(0),
            ],
        };
        let text = block
            .copies(10, 2, &[1.0, 2.5, -3.0, 1e-7], 2, &["a", "b''c"])
            .unwrap();
        assert_eq!(
            text,
            "#10=CARTESIAN_POINT('a',(1.0,2.5));\n#11=X(#10);\n\
             #12=CARTESIAN_POINT('b''c',(-3.0,1.E-7));\n#13=X(#12);\n"
        );
    }

    #[test]
    fn copies_refuse_what_does_not_fit() {
        let block = Block {
            pieces: vec!["(".into(), ")".into()],
            slots: vec![Slot::Real(1)],
        };
        assert!(block.copies(1, 1, &[1.0, 2.0], 2, &["a"]).is_ok());
        assert!(block.copies(1, 1, &[1.0], 2, &["a"]).is_err());
        assert!(block.copies(1, 1, &[1.0, 2.0], 1, &["a", "b"]).is_err());
        assert!(block.copies(1, 1, &[1.0, f64::NAN], 2, &["a"]).is_err());
        let unpaired = Block {
            pieces: vec!["(".into()],
            slots: vec![Slot::Name],
        };
        assert!(unpaired.copies(1, 1, &[], 0, &["a"]).is_err());
    }
}
