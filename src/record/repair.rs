//! Re-finalizing a recording whose writer died before it wrote the footer (a SIGKILL, a power
//! loss): every complete message is read back and written again, footer included. A message cut off
//! by the kill is dropped; nothing before it is lost.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::Path;

use rerun::external::re_log_encoding::{
    CrateVersion, DecodeError, DecoderApp, EncodeError, Encoder, EncodingOptions,
};

/// What [`refinalize`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refinalized {
    /// The recording has its footer: left as it is.
    Complete,
    /// The footer was missing: the file now holds its `messages` complete messages and a footer.
    Repaired { messages: usize },
}

/// Failure to repair a recording.
#[derive(Debug, thiserror::Error)]
pub enum RepairError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not a readable recording: {source}")]
    Decode { path: String, source: DecodeError },
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot encode {path}: {source}")]
    Encode { path: String, source: EncodeError },
}

/// Gives the recording at `path` its footer if it has none (written next to it, then renamed over
/// it, so a failure leaves the original untouched).
pub fn refinalize(path: &Path) -> Result<Refinalized, RepairError> {
    let shown = path.display().to_string();
    let open = |p: &Path| {
        File::open(p).map_err(|source| RepairError::Read {
            path: shown.clone(),
            source,
        })
    };
    if has_footer(path, open(path)?)? {
        return Ok(Refinalized::Complete);
    }
    let tmp = path.with_extension("rrd.repair");
    let written = File::create(&tmp).map_err(|source| RepairError::Write {
        path: tmp.display().to_string(),
        source,
    })?;
    let encode = |source| RepairError::Encode {
        path: shown.clone(),
        source,
    };
    let result = (|| {
        let mut encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            BufWriter::new(written),
        )
        .map_err(encode)?;
        let mut messages = 0;
        for msg in DecoderApp::decode_lazy(BufReader::new(open(path)?)) {
            // A decoding error can only be the message the kill cut off: keep what came before.
            let Ok(msg) = msg else { break };
            encoder.append(&msg).map_err(encode)?;
            messages += 1;
        }
        encoder.finish().map_err(encode)?;
        encoder.flush_blocking().map_err(encode)?;
        Ok(messages)
    })();
    let messages = match result {
        Ok(m) => m,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    std::fs::rename(&tmp, path).map_err(|source| RepairError::Write {
        path: shown.clone(),
        source,
    })?;
    Ok(Refinalized::Repaired { messages })
}

/// Whether the recording read from `file` ends with a footer (decoding it to the end).
fn has_footer(path: &Path, file: File) -> Result<bool, RepairError> {
    let mut it = DecoderApp::decode_lazy(BufReader::new(file));
    for msg in it.by_ref() {
        if msg.is_err() {
            return Ok(false);
        }
    }
    it.rrd_manifests()
        .map(|m| !m.is_empty())
        .map_err(|source| RepairError::Decode {
            path: path.display().to_string(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RrdWriter;
    use rerun::Points3D;

    /// A recording of `n` points on `sim_time`, finished or (like a killed writer) not.
    fn recording(path: &Path, n: usize, finish: bool) {
        let mut rec = RrdWriter::create(path, "repair-test", "test").expect("create");
        for k in 0..n {
            rec.log_sim(
                "points",
                k as f64 * 0.1,
                &Points3D::new([[k as f32, 0.0, 1.0]]),
            )
            .expect("log");
        }
        if finish {
            rec.finish().expect("finish");
        } else {
            // Flushed but never finished: what a SIGKILL leaves.
            rec.abandon();
        }
    }

    fn messages(path: &Path) -> usize {
        let file = File::open(path).expect("open");
        DecoderApp::decode_lazy(BufReader::new(file))
            .filter(Result::is_ok)
            .count()
    }

    #[test]
    fn a_recording_without_footer_gets_one_and_keeps_every_message() {
        let dir = tempfile::tempdir().expect("tempdir");
        let killed = dir.path().join("killed.rrd");
        recording(&killed, 40, false);
        let before = messages(&killed);
        assert!(!has_footer(&killed, File::open(&killed).expect("open")).expect("readable"));
        assert_eq!(
            refinalize(&killed).expect("repaired"),
            Refinalized::Repaired { messages: before }
        );
        assert!(has_footer(&killed, File::open(&killed).expect("open")).expect("readable"));
        assert_eq!(messages(&killed), before);
        assert_eq!(
            refinalize(&killed).expect("complete"),
            Refinalized::Complete
        );

        // A message cut off in the middle is dropped; the ones before it are kept.
        let cut = dir.path().join("cut.rrd");
        let bytes = std::fs::read(&killed).expect("read");
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
        let Refinalized::Repaired { messages: kept } = refinalize(&cut).expect("repaired") else {
            panic!("the cut file had no footer");
        };
        assert!(kept > 0 && kept < before, "{kept} of {before}");
        assert_eq!(messages(&cut), kept);

        let whole = dir.path().join("whole.rrd");
        recording(&whole, 40, true);
        let bytes = std::fs::read(&whole).expect("read");
        assert_eq!(refinalize(&whole).expect("complete"), Refinalized::Complete);
        assert_eq!(
            std::fs::read(&whole).expect("read"),
            bytes,
            "left untouched"
        );
    }
}
