//! Little-endian bytes for the store's binary files (`indirect.bin`, shard files): writing,
//! and reading with every read checked against the bytes left and every count against what
//! they can still hold, so that a truncated or forged file is refused with its cause, never
//! read past or allocated for.

use crate::bake::Condition;

/// Where the `put_*` writers put bytes: a `Vec` (an image built whole) or a `sink::Sink`
/// (written to a file, or only hashed, as they come).
pub(crate) trait Put {
    fn put(&mut self, bytes: &[u8]);
}

impl Put for Vec<u8> {
    fn put(&mut self, bytes: &[u8]) {
        self.extend_from_slice(bytes);
    }
}

pub(crate) fn put_u32(out: &mut impl Put, value: u32) {
    out.put(&value.to_le_bytes());
}

pub(crate) fn put_u64(out: &mut impl Put, value: u64) {
    out.put(&value.to_le_bytes());
}

pub(crate) fn put_f32s(out: &mut impl Put, values: &[f32]) {
    // In runs of 1024, so that a sink is called once per 4 KiB.
    let mut run = [0u8; 4096];
    for chunk in values.chunks(1024) {
        for (bytes, value) in run.chunks_exact_mut(4).zip(chunk) {
            bytes.copy_from_slice(&value.to_le_bytes());
        }
        out.put(&run[..4 * chunk.len()]);
    }
}

/// A condition as |P|, |A| and their object ids.
pub(crate) fn put_condition(out: &mut impl Put, condition: &Condition) {
    put_u32(out, condition.present.len() as u32);
    put_u32(out, condition.absent.len() as u32);
    for &object in condition.present.iter().chain(&condition.absent) {
        put_u32(out, object);
    }
}

pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes, at: 0 }
    }

    /// Bytes not yet read.
    pub(crate) fn left(&self) -> usize {
        self.bytes.len() - self.at
    }

    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&end| end <= self.bytes.len())
            .ok_or_else(|| format!("ends at byte {} before its data does", self.bytes.len()))?;
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }

    pub(crate) fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub(crate) fn u64(&mut self) -> Result<u64, String> {
        let b = self.take(8)?;
        let mut word = [0u8; 8];
        word.copy_from_slice(b);
        Ok(u64::from_le_bytes(word))
    }

    pub(crate) fn u16(&mut self) -> Result<u16, String> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    pub(crate) fn f32(&mut self) -> Result<f32, String> {
        self.u32().map(f32::from_bits)
    }

    /// `n` f32s.
    pub(crate) fn f32s(&mut self, n: usize) -> Result<Vec<f32>, String> {
        let bytes = self.take(n.checked_mul(4).ok_or("a float count overflows")?)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    /// Whether the next `N` bytes are all zero; if so, they are read.
    pub(crate) fn skip_zeros<const N: usize>(&mut self) -> bool {
        let zero = self
            .bytes
            .get(self.at..self.at + N)
            .is_some_and(|b| b.iter().all(|&byte| byte == 0));
        if zero {
            self.at += N;
        }
        zero
    }

    /// A count of items of at least `item_bytes` each that must still fit in the file.
    pub(crate) fn count(&mut self, item_bytes: usize, what: &str) -> Result<usize, String> {
        let count = self.u32()? as usize;
        let left = self.left();
        if count.saturating_mul(item_bytes) > left {
            return Err(format!(
                "claims {count} {what}, more than its {left} bytes hold"
            ));
        }
        Ok(count)
    }

    /// A condition (`put_condition`) whose ids are sorted, distinct and below `objects`.
    pub(crate) fn condition(&mut self, objects: u32) -> Result<Condition, String> {
        let present = self.count(4, "present objects")?;
        let absent = self.count(4, "absent objects")?;
        let mut ids = |n: usize| -> Result<Vec<u32>, String> {
            let list: Vec<u32> = self
                .take(4 * n)?
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if list.iter().any(|&m| m >= objects) || list.windows(2).any(|w| w[0] >= w[1]) {
                return Err(format!(
                    "a condition's objects {list:?} are not sorted ids below {objects}"
                ));
            }
            Ok(list)
        };
        let present = ids(present)?;
        let absent = ids(absent)?;
        Ok(Condition { present, absent })
    }
}
