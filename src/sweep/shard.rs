//! A disjoint slice of a sweep for one task of a cluster's job array: shard K of N runs the
//! sweep's runs whose index is K modulo N, so the N shards together run every run exactly once
//! and, sorted by index, equal the unsharded sweep. The cluster's own scheduler starts the N
//! tasks; geoloop only reads which one it is.

/// One slice of a sweep: `index` of `count`, 0-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// Why a shard could not be chosen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShardError {
    /// `--shard` is not `K/N` with 0 <= K < N.
    #[error("--shard {text:?}: {why}; accepted: K/N with 0 <= K < N (0-based), e.g. 0/4 .. 3/4")]
    Malformed { text: String, why: String },
    /// An environment variable of the cluster's array holds no usable number.
    #[error("{variable} = {value:?}: {why}")]
    Environment {
        variable: &'static str,
        value: String,
        why: String,
    },
}

impl Shard {
    /// The whole sweep.
    pub fn whole() -> Self {
        Self { index: 0, count: 1 }
    }

    /// Whether run `run_index` of the sweep belongs to this shard.
    pub fn holds(&self, run_index: usize) -> bool {
        run_index % self.count == self.index
    }

    /// From `K/N`.
    pub fn parse(text: &str) -> Result<Self, ShardError> {
        let malformed = |why: &str| ShardError::Malformed {
            text: text.to_string(),
            why: why.to_string(),
        };
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| malformed("no '/' between K and N"))?;
        let index: usize = k
            .trim()
            .parse()
            .map_err(|_| malformed("K is not a whole number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| malformed("N is not a whole number"))?;
        Self::checked(index, count).map_err(|why| malformed(&why))
    }

    fn checked(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("N is 0".into());
        }
        if index >= count {
            return Err(format!("K = {index} is not below N = {count}"));
        }
        Ok(Self { index, count })
    }

    /// The shard a cluster's array task is, from its environment (`lookup` reads a variable):
    /// Slurm job arrays (`SLURM_ARRAY_TASK_ID` minus `SLURM_ARRAY_TASK_MIN` when set, of
    /// `SLURM_ARRAY_TASK_COUNT`), or a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`, of
    /// `shards`, the `--shards N` the manifest passes). `None` when neither is set.
    pub fn from_environment(
        lookup: impl Fn(&str) -> Option<String>,
        shards: Option<usize>,
    ) -> Result<Option<Self>, ShardError> {
        let number = |variable: &'static str| -> Result<Option<usize>, ShardError> {
            match lookup(variable) {
                None => Ok(None),
                Some(value) => {
                    value
                        .trim()
                        .parse()
                        .map(Some)
                        .map_err(|_| ShardError::Environment {
                            variable,
                            value,
                            why: "not a whole number".into(),
                        })
                }
            }
        };
        let environment =
            |variable: &'static str, value: usize, why: String| ShardError::Environment {
                variable,
                value: value.to_string(),
                why,
            };
        if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
            let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let count = match number("SLURM_ARRAY_TASK_COUNT")? {
                Some(count) => count,
                None => shards.ok_or_else(|| {
                    environment(
                        "SLURM_ARRAY_TASK_ID",
                        id,
                        "SLURM_ARRAY_TASK_COUNT is not set; pass --shards N".into(),
                    )
                })?,
            };
            let index = id.checked_sub(min).ok_or_else(|| {
                environment(
                    "SLURM_ARRAY_TASK_ID",
                    id,
                    format!("below SLURM_ARRAY_TASK_MIN = {min}"),
                )
            })?;
            return Self::checked(index, count)
                .map(Some)
                .map_err(|why| environment("SLURM_ARRAY_TASK_ID", id, why));
        }
        if let Some(index) = number("JOB_COMPLETION_INDEX")? {
            let count = shards.ok_or_else(|| {
                environment(
                    "JOB_COMPLETION_INDEX",
                    index,
                    "a Kubernetes Indexed Job needs --shards N (its completions)".into(),
                )
            })?;
            return Self::checked(index, count)
                .map(Some)
                .map_err(|why| environment("JOB_COMPLETION_INDEX", index, why));
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            pairs
                .iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shards_split_every_run_exactly_once() {
        let shards: Vec<Shard> = (0..4)
            .map(|k| Shard::parse(&format!("{k}/4")).unwrap())
            .collect();
        for run in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.holds(run)).count(), 1);
        }
        assert!(Shard::whole().holds(17));
    }

    #[test]
    fn bad_shards_are_refused_with_what_is_accepted() {
        let error = Shard::parse("5/4").unwrap_err().to_string();
        assert_eq!(
            error,
            "--shard \"5/4\": K = 5 is not below N = 4; accepted: K/N with 0 <= K < N (0-based), e.g. 0/4 .. 3/4"
        );
        assert!(
            Shard::parse("1/0")
                .unwrap_err()
                .to_string()
                .contains("N is 0")
        );
        assert!(
            Shard::parse("3")
                .unwrap_err()
                .to_string()
                .contains("no '/'")
        );
        assert!(
            Shard::parse("a/4")
                .unwrap_err()
                .to_string()
                .contains("K is not")
        );
    }

    #[test]
    fn slurm_and_kubernetes_arrays_name_the_shard() {
        let slurm = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ];
        assert_eq!(
            Shard::from_environment(env(&slurm), None).unwrap(),
            Some(Shard { index: 2, count: 8 })
        );
        let k8s = [("JOB_COMPLETION_INDEX", "5")];
        assert_eq!(
            Shard::from_environment(env(&k8s), Some(10)).unwrap(),
            Some(Shard {
                index: 5,
                count: 10
            })
        );
        assert!(
            Shard::from_environment(env(&k8s), None)
                .unwrap_err()
                .to_string()
                .contains("--shards N")
        );
        let bad = [("SLURM_ARRAY_TASK_ID", "x")];
        assert!(Shard::from_environment(env(&bad), None).is_err());
        assert_eq!(Shard::from_environment(env(&[]), None).unwrap(), None);
    }
}
