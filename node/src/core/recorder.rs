//! The recorder's side of a step: each step's record into the KPIs, the reward column and
//! `steps.csv`; at the end of the episode, `summary.json`.

use std::path::Path;

use anyhow::Result;
use vavswarm_agents::{KpiConfig, Kpis, RecordReward, RewardConfig};
use vavswarm_proto::v1::StepRecord;
use vavswarm_run::steps::StepsCsv;

/// What the recorder does with each record, bus or no bus: the KPIs, the reward column and
/// `steps.csv`; at the end, `summary.json`.
pub(crate) struct RecordSink {
    run_id: String,
    csv: StepsCsv,
    step_reward: RecordReward,
    reward_sum: f64,
    reward_steps: u64,
    kpis: Kpis,
    /// Each zone agent's dropped-message count, as its last record carried it.
    dropped: Vec<u64>,
}

impl RecordSink {
    /// A sink of run `run_id`'s records of `zones` zones, writing `steps.csv` into `run_dir`.
    pub(crate) fn new(
        run_id: &str,
        run_dir: &Path,
        zones: u32,
        kpis: KpiConfig,
        reward: RewardConfig,
    ) -> Result<Self> {
        let csv = StepsCsv::create(&run_dir.join("steps.csv"), zones)?;
        Ok(RecordSink {
            run_id: run_id.to_string(),
            csv,
            step_reward: RecordReward::new(reward),
            reward_sum: 0.0,
            reward_steps: 0,
            kpis: Kpis::new(run_id, kpis),
            dropped: vec![0; zones as usize],
        })
    }

    /// Adds one record: duplicates and strangers are counted by the KPIs, not written.
    pub(crate) fn add(&mut self, record: &StepRecord) -> Result<()> {
        if !self.kpis.add(record) {
            return Ok(());
        }
        let reward = self.step_reward.of(record);
        if reward.is_finite() {
            self.reward_sum += reward;
            self.reward_steps += 1;
        }
        self.csv.write(record, reward)?;
        for (slot, zone) in self.dropped.iter_mut().zip(&record.zones) {
            *slot = (*slot).max(zone.dropped);
        }
        Ok(())
    }

    /// Flushes `steps.csv` and writes `summary.json` into `run_dir`: the KPIs of the records
    /// it holds, which of the episode's `total` steps it does not (`missing`, as ranges), and
    /// the shadows' agreement if there are shadows.
    pub(crate) fn finish(
        mut self,
        run_dir: &Path,
        undecodable: u64,
        total: u64,
        missing: &[(u64, u64)],
        repeated: u64,
        shadows: Option<serde_json::Value>,
    ) -> Result<()> {
        self.csv.flush()?;
        let dropped_by_zones: u64 = self.dropped.iter().sum();
        let summary = vavswarm_run::Summary {
            run_id: self.run_id.clone(),
            records: vavswarm_run::Records {
                steps: self.kpis.steps(),
                of: total,
                missing: missing.to_vec(),
                repeated,
            },
            kpis: self.kpis.summary(),
            reward: vavswarm_run::RewardTotals {
                mean_per_step: self.reward_sum / self.reward_steps.max(1) as f64,
                sum: self.reward_sum,
                steps: self.reward_steps,
            },
            dropped_messages: vavswarm_run::DroppedMessages {
                by_zone_agents: dropped_by_zones,
                undecodable_at_recorder: undecodable,
            },
            shadows,
        };
        summary.write(&run_dir.join("summary.json"))?;
        tracing::info!(steps = self.kpis.steps(), "summary written");
        Ok(())
    }
}
