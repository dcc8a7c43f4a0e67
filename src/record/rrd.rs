//! A deterministic `.rrd` writer. The Rerun SDK's `RecordingStream` stamps rows and chunks with
//! wall-clock-based ids and adds a `log_time` timeline, so two runs never give the same bytes. This writer
//! builds the chunks itself with ids drawn from a counter seeded by (recording id, stream name), writes
//! them straight to Rerun's own encoder, and finishes the file (footer included) on `finish` or drop.

use std::fs::File;
use std::hash::{Hash, Hasher};
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use rerun::external::re_log_encoding::{CrateVersion, EncodeError, Encoder, EncodingOptions};
use rerun::external::re_log_types::{
    ApplicationId, BlueprintActivationCommand, LogMsg, SetStoreInfo, StoreId, StoreInfo, StoreKind,
    StoreSource,
};
use rerun::external::re_tuid::Tuid;
use rerun::log::{Chunk, ChunkId, RowId};
use rerun::{AsComponents, EntityPath, TimeCell, TimePoint};

use super::APP_ID;

/// Failure to write a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create {path}: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot encode the recording: {0}")]
    Encode(#[from] EncodeError),
    #[error("cannot build a chunk for {entity}: {message}")]
    Chunk { entity: String, message: String },
}

/// Writes one recording (and optionally its blueprint) to a `.rrd` stream, deterministically.
pub struct RrdWriter<W: Write> {
    encoder: Option<Encoder<W>>,
    recording: StoreId,
    /// Upper 64 bits of every id this writer makes; distinct per stream so merged files never collide.
    id_base: u64,
    next_id: u64,
    /// When the buffered bytes last went to the file.
    flushed: Instant,
}

/// Longest time logged data stays in the writer's buffer (wall time).
const FLUSH_EVERY: Duration = Duration::from_secs(1);

impl RrdWriter<BufWriter<File>> {
    /// Creates `path` and starts the recording `recording_id` in it; `stream` names the writing process.
    pub fn create(path: &Path, recording_id: &str, stream: &str) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.display().to_string(),
            source,
        })?;
        Self::new(BufWriter::new(file), recording_id, stream)
    }
}

impl<W: Write> RrdWriter<W> {
    pub fn new(write: W, recording_id: &str, stream: &str) -> Result<Self, RecordError> {
        let encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            write,
        )?;
        let mut hasher = std::collections::hash_map::DefaultHasher::new();
        (recording_id, stream).hash(&mut hasher);
        let mut writer = Self {
            encoder: Some(encoder),
            recording: StoreId::new(StoreKind::Recording, APP_ID, recording_id),
            id_base: hasher.finish() >> 1,
            next_id: 0,
            flushed: Instant::now(),
        };
        let info = writer.store_info(writer.recording.clone());
        writer.append(&info)?;
        Ok(writer)
    }

    fn store_info(&mut self, store_id: StoreId) -> LogMsg {
        let row_id = self.next_tuid();
        LogMsg::SetStoreInfo(SetStoreInfo {
            row_id,
            info: StoreInfo::new(store_id, StoreSource::Other("kestrel".into())),
        })
    }

    fn next_tuid(&mut self) -> Tuid {
        self.next_id += 1;
        Tuid::from_nanos_and_inc(self.id_base, self.next_id)
    }

    fn append(&mut self, msg: &LogMsg) -> Result<(), RecordError> {
        let Some(e) = self.encoder.as_mut() else {
            return Ok(());
        };
        e.append(msg)?;
        // What reached the file survives a hard kill of this process (only the footer is missing,
        // and `kestrel clean` writes it); so the buffer goes out at least every FLUSH_EVERY.
        if self.flushed.elapsed() >= FLUSH_EVERY {
            e.flush_blocking()?;
            self.flushed = Instant::now();
        }
        Ok(())
    }

    fn chunk(
        &mut self,
        entity: &EntityPath,
        timepoint: TimePoint,
        archetype: &dyn AsComponents,
    ) -> Result<Chunk, RecordError> {
        let chunk_id = ChunkId::from_tuid(self.next_tuid());
        let row_id = RowId::from_tuid(self.next_tuid());
        Chunk::builder_with_id(chunk_id, entity.clone())
            .with_archetype(row_id, timepoint, archetype)
            .build()
            .map_err(|e| RecordError::Chunk {
                entity: entity.to_string(),
                message: e.to_string(),
            })
    }

    fn send(&mut self, store: StoreId, chunk: &Chunk) -> Result<(), RecordError> {
        let msg = chunk.to_arrow_msg().map_err(|e| RecordError::Chunk {
            entity: chunk.entity_path().to_string(),
            message: e.to_string(),
        })?;
        self.append(&LogMsg::ArrowMsg(store, msg))
    }

    /// Logs `archetype` at `entity` for all times (static).
    pub fn log_static(
        &mut self,
        entity: impl Into<EntityPath>,
        archetype: &dyn AsComponents,
    ) -> Result<(), RecordError> {
        let chunk = self.chunk(&entity.into(), TimePoint::default(), archetype)?;
        self.send(self.recording.clone(), &chunk)
    }

    /// Logs `archetype` at `entity` at the given points of named timelines.
    pub fn log_at(
        &mut self,
        entity: impl Into<EntityPath>,
        times: &[(&'static str, TimeCell)],
        archetype: &dyn AsComponents,
    ) -> Result<(), RecordError> {
        let mut timepoint = TimePoint::default();
        for (name, cell) in times {
            timepoint.insert_cell(*name, *cell);
        }
        let chunk = self.chunk(&entity.into(), timepoint, archetype)?;
        self.send(self.recording.clone(), &chunk)
    }

    /// Logs `archetype` at `entity` at simulated time `t` seconds.
    pub fn log_sim(
        &mut self,
        entity: impl Into<EntityPath>,
        t: f64,
        archetype: &dyn AsComponents,
    ) -> Result<(), RecordError> {
        self.log_at(
            entity,
            &[(
                super::SIM_TIME,
                TimeCell::from_duration_nanos((t * 1e9).round() as i64),
            )],
            archetype,
        )
    }

    /// Logs several rows of `entity` at once, one per (simulated time s, archetype), as one chunk:
    /// far smaller and faster than a chunk per row for time series.
    pub fn log_sim_batch(
        &mut self,
        entity: impl Into<EntityPath>,
        rows: &[(f64, &dyn AsComponents)],
    ) -> Result<(), RecordError> {
        if rows.is_empty() {
            return Ok(());
        }
        let entity = entity.into();
        let chunk_id = ChunkId::from_tuid(self.next_tuid());
        let mut builder = Chunk::builder_with_id(chunk_id, entity.clone());
        for (t, archetype) in rows {
            let mut timepoint = TimePoint::default();
            timepoint.insert_cell(
                super::SIM_TIME,
                TimeCell::from_duration_nanos((t * 1e9).round() as i64),
            );
            let row_id = RowId::from_tuid(self.next_tuid());
            builder = builder.with_archetype(row_id, timepoint, *archetype);
        }
        let chunk = builder.build().map_err(|e| RecordError::Chunk {
            entity: entity.to_string(),
            message: e.to_string(),
        })?;
        self.send(self.recording.clone(), &chunk)
    }

    /// Names the recording in the viewer's source list (no start time: it would break reproducibility).
    pub fn set_recording_name(&mut self, name: &str) -> Result<(), RecordError> {
        self.log_static(
            EntityPath::properties(),
            &rerun::RecordingInfo::new().with_name(name),
        )
    }

    /// Writes `blueprint` as this recording's default and active blueprint.
    pub fn send_blueprint(
        &mut self,
        blueprint: &super::blueprint::Blueprint,
    ) -> Result<(), RecordError> {
        let recording_id = self.recording.recording_id().clone();
        let store = StoreId::new(
            StoreKind::Blueprint,
            ApplicationId::from(APP_ID),
            format!("{}-blueprint", recording_id.as_str()),
        );
        let info = self.store_info(store.clone());
        self.append(&info)?;
        let mut timepoint = TimePoint::default();
        timepoint.insert_cell("blueprint", TimeCell::from_sequence(0));
        for (entity, archetype) in blueprint.rows() {
            let chunk = self.chunk(&entity, timepoint.clone(), archetype.as_ref())?;
            self.send(store.clone(), &chunk)?;
        }
        self.append(&LogMsg::BlueprintActivationCommand(
            BlueprintActivationCommand {
                blueprint_id: store,
                make_active: true,
                make_default: true,
            },
        ))
    }

    /// Writes the footer and flushes; the file is complete after this.
    pub fn finish(mut self) -> Result<W, RecordError> {
        self.finish_in_place()?;
        match self.encoder.take() {
            Some(e) => Ok(e.into_inner()?),
            None => Err(RecordError::Encode(EncodeError::AlreadyUnwrapped)),
        }
    }

    /// Flushes and stops without a footer, as a killed writer would (for tests of the repair).
    #[cfg(test)]
    pub(crate) fn abandon(mut self) {
        if let Some(mut e) = self.encoder.take() {
            let _ = e.flush_blocking();
            e.do_not_emit_footer();
        }
    }

    /// Writes the footer and flushes, keeping the writer (nothing can be logged afterwards).
    pub fn finish_in_place(&mut self) -> Result<(), RecordError> {
        if let Some(e) = self.encoder.as_mut() {
            e.finish()?;
            e.flush_blocking()?;
        }
        Ok(())
    }
}

impl<W: Write> Drop for RrdWriter<W> {
    fn drop(&mut self) {
        // Every exit path leaves a complete file; errors here have nowhere to go but stderr.
        if let Err(e) = self.finish_in_place() {
            eprintln!("kestrel: could not finalize a recording: {e}");
        }
    }
}
