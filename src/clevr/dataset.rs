//! Whole datasets: many scenes and their questions, in the batch formats of
//! `hal answer --scenes … --questions …` (what `hal clevr generate` writes).
//!
//! - `scenes.jsonl`: one scene per line, hal's scene JSON with CLEVR's
//!   `relationships` table (so every reader sees CLEVR's relation graph);
//! - `questions.jsonl`: one question per line,
//!   `{"scene_index", "question", "answer", "program", "template_filename", "question_family_index"}`
//!   (`program` in CLEVR's JSON node form, `answer` as CLEVR writes it).
//!
//! Questions follow CLEVR's main loop ([`QuestionGenerator::questions_for_scene`],
//! counts reset every `reset_counts_every` scenes). Scenes and questions draw
//! from two `ChaCha8Rng` streams of the one seed, so a seed fixes the files
//! byte for byte.

use super::question::{Question, QuestionGenerator};
use super::scene_gen::{SceneConfig, SceneConfigError};
use super::templates::clevr_templates;
use crate::scene::Scene;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetConfig {
    /// number of scenes
    pub scenes: usize,
    /// the one seed
    pub seed: u64,
    /// families instantiated per scene, one question each (CLEVR's `templates_per_image`, 10)
    pub questions_per_scene: usize,
    /// scenes between resets of the answer and family counts (CLEVR 250)
    pub reset_counts_every: usize,
    /// the scene rules
    pub scene: SceneConfig,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            scenes: 10,
            seed: 0,
            questions_per_scene: 10,
            reset_counts_every: 250,
            scene: SceneConfig::default(),
        }
    }
}

/// Generated scenes and questions.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// the scenes
    pub scenes: Vec<Scene>,
    /// (scene index, question)
    pub questions: Vec<(usize, Question)>,
}

impl DatasetConfig {
    /// Generate the dataset.
    pub fn generate(&self) -> Result<Dataset, SceneConfigError> {
        let mut scene_rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut question_rng = ChaCha8Rng::seed_from_u64(self.seed);
        question_rng.set_stream(1);
        let mut generator = QuestionGenerator::new(clevr_templates());
        let mut scenes = Vec::with_capacity(self.scenes);
        let mut questions = Vec::new();
        for i in 0..self.scenes {
            if self.reset_counts_every > 0 && i % self.reset_counts_every == 0 {
                generator.reset_counts();
            }
            let s = self.scene.generate(&mut scene_rng)?;
            let qs = generator.questions_for_scene(&s, self.questions_per_scene, &mut question_rng);
            questions.extend(qs.into_iter().map(|q| (i, q)));
            scenes.push(s);
        }
        Ok(Dataset { scenes, questions })
    }
}

impl Dataset {
    /// `scenes.jsonl`: one scene JSON per line.
    pub fn scenes_jsonl(&self) -> String {
        self.scenes.iter().map(|s| s.to_json() + "\n").collect()
    }

    /// `questions.jsonl`: one question per line (see the module docs).
    pub fn questions_jsonl(&self) -> String {
        let templates = clevr_templates();
        self.questions
            .iter()
            .map(|(i, q)| {
                let t = &templates.families[q.family];
                let line = serde_json::json!({
                    "scene_index": i,
                    "question": q.text,
                    "answer": q.answer.to_string(),
                    "program": q.program_json(),
                    "template_filename": t.file,
                    "question_family_index": t.index,
                });
                line.to_string() + "\n"
            })
            .collect()
    }

    /// Write `scenes.jsonl` and `questions.jsonl` into `dir` (created if missing).
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("scenes.jsonl"), self.scenes_jsonl())?;
        std::fs::write(dir.join("questions.jsonl"), self.questions_jsonl())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_read_back() {
        let d = DatasetConfig { scenes: 4, seed: 9, ..Default::default() }.generate().unwrap();
        assert_eq!(d.scenes.len(), 4);
        assert!(d.questions.len() >= 30, "{}", d.questions.len());
        for (line, s) in d.scenes_jsonl().lines().zip(&d.scenes) {
            // (scene JSON does not carry `directions`; the relation table is there)
            let back = Scene::from_json(line).unwrap();
            assert_eq!((&back.objects, &back.relationships), (&s.objects, &s.relationships));
        }
        for (line, (i, q)) in d.questions_jsonl().lines().zip(&d.questions) {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            assert_eq!(v["scene_index"], *i);
            assert_eq!(v["question"], q.text.as_str());
            assert_eq!(v["answer"], q.answer.to_string());
            let nodes = super::super::parse_program_json(&v["program"].to_string()).unwrap();
            assert_eq!(nodes, q.program);
        }
        let again = DatasetConfig { scenes: 4, seed: 9, ..Default::default() }.generate().unwrap();
        assert_eq!(again.questions_jsonl(), d.questions_jsonl());
    }
}
