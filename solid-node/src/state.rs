//! Byte-exact checkpoints of the body (FMI SerializeFMUState): every field of the dynamic
//! state as little-endian numbers behind a tag; the configuration comes from the parameters
//! of the instance the state is restored into.

use crate::body::Body;

const MAGIC: &[u8; 8] = b"SOLIDST1";

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.f64(x));
    }
    fn pairs(&mut self, v: &[[f64; 2]]) {
        self.u64(v.len() as u64);
        v.iter().flatten().for_each(|&x| self.f64(x));
    }
    fn bools(&mut self, v: impl Iterator<Item = bool>, len: usize) {
        self.u64(len as u64);
        v.for_each(|b| self.0.push(u8::from(b)));
    }
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        if self.0.len() < n {
            return Err("solid state is truncated".into());
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    fn u64(&mut self) -> Result<u64, String> {
        let mut b = [0u8; 8];
        b.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(b))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn len(&mut self, limit: usize) -> Result<usize, String> {
        let n = self.u64()? as usize;
        if n > limit {
            return Err(format!(
                "solid state declares {n} entries, more than the {limit} bytes left"
            ));
        }
        Ok(n)
    }
    fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.len(self.0.len() / 8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn pairs(&mut self) -> Result<Vec<[f64; 2]>, String> {
        let n = self.len(self.0.len() / 16)?;
        (0..n).map(|_| Ok([self.f64()?, self.f64()?])).collect()
    }
    fn bools(&mut self) -> Result<Vec<bool>, String> {
        let n = self.len(self.0.len())?;
        Ok(self.take(n)?.iter().map(|&b| b != 0).collect())
    }
}

pub fn encode(b: &Body, time: f64) -> Vec<u8> {
    let mut w = Writer(MAGIC.to_vec());
    w.f64(time);
    for v in [b.mesh_version, b.remesh_count, b.step_count] {
        w.u64(v);
    }
    w.f64(b.mesh_size);
    w.f64(b.target_area);
    w.f64(b.area_corrected);
    w.pairs(&b.nodes);
    w.pairs(&b.initial);
    w.pairs(&b.velocity);
    w.pairs(&b.acceleration);
    w.f64s(&b.pressure);
    w.f64s(&b.water_pressure);
    w.pairs(&b.darcy_force);
    w.u64(b.triangles.len() as u64);
    b.triangles.iter().flatten().for_each(|&i| w.u64(i as u64));
    w.f64s(&b.quality_at_mesh);
    w.f64s(&b.viscosity);
    w.f64s(&b.shear_rate);
    w.bools(b.fixed.iter().flatten().copied(), 2 * b.fixed.len());
    w.bools(b.pressure_fixed.iter().copied(), b.pressure_fixed.len());
    // Appended after the first version of the format: a state without it reads as 0. The
    // first two words are reserved (an earlier solver's lagged countdown), written as 0.
    w.u64(0);
    w.u64(0);
    w.u64(u64::from(b.skip_ldlt_attempt));
    w.0
}

/// Restore into `body` (configured by the same parameters); returns the saved time.
pub fn decode(body: &mut Body, bytes: &[u8]) -> Result<f64, String> {
    let mut r = Reader(bytes);
    if r.take(8)? != MAGIC {
        return Err("not a solid-node state (bad magic)".into());
    }
    let time = r.f64()?;
    let mut b = body.clone();
    b.mesh_version = r.u64()?;
    b.remesh_count = r.u64()?;
    b.step_count = r.u64()?;
    b.mesh_size = r.f64()?;
    b.target_area = r.f64()?;
    b.area_corrected = r.f64()?;
    b.nodes = r.pairs()?;
    b.initial = r.pairs()?;
    b.velocity = r.pairs()?;
    b.acceleration = r.pairs()?;
    b.pressure = r.f64s()?;
    b.water_pressure = r.f64s()?;
    b.darcy_force = r.pairs()?;
    let nt = r.len(r.0.len() / 24)?;
    let n = b.nodes.len();
    let mut triangles = Vec::with_capacity(nt);
    for _ in 0..nt {
        let mut t = [0usize; 3];
        for k in &mut t {
            let i = r.u64()? as usize;
            if i >= n {
                return Err(format!("solid state: triangle refers to node {i} of {n}"));
            }
            *k = i;
        }
        triangles.push(t);
    }
    b.triangles = triangles;
    b.quality_at_mesh = r.f64s()?;
    b.viscosity = r.f64s()?;
    b.shear_rate = r.f64s()?;
    let fixed = r.bools()?;
    b.fixed = fixed.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    b.pressure_fixed = r.bools()?;
    // Appended fields: a state written before them reads them as 0.
    let mut appended = || -> Result<u32, String> {
        if r.0.is_empty() {
            Ok(0)
        } else {
            u32::try_from(r.u64()?)
                .map_err(|_| "solid state: lagged step count out of range".into())
        }
    };
    // The reserved words: read and not used.
    appended()?;
    appended()?;
    b.skip_ldlt_attempt = match appended()? {
        0 => false,
        1 => true,
        v => return Err(format!("solid state: LDLT attempt flag {v} is not 0 or 1")),
    };
    let per_node = [
        b.initial.len(),
        b.velocity.len(),
        b.acceleration.len(),
        b.pressure.len(),
        b.water_pressure.len(),
        b.darcy_force.len(),
        b.fixed.len(),
        b.pressure_fixed.len(),
    ];
    let per_tri = [
        b.quality_at_mesh.len(),
        b.viscosity.len(),
        b.shear_rate.len(),
    ];
    if per_node.iter().any(|&l| l != n) || per_tri.iter().any(|&l| l != nt) || !r.0.is_empty() {
        return Err("solid state is inconsistent (array lengths differ or trailing bytes)".into());
    }
    *body = b;
    Ok(time)
}
