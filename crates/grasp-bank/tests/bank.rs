//! Building a bank: factories per backend kind (a backend written outside the crate,
//! as the simulator's will be), construction and load errors, in-process calls.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use grasp_bank::{
    Backend, BackendError, Bank, BankError, BoxFuture, NdArray, Registry, Session, SkillSpec, Step,
    Value,
};

/// A stand-in for the simulator's backend: one instance behind several skills,
/// done once it has "seen the effects" (here: after two calls).
#[derive(Default)]
struct FakeSim {
    loads: AtomicUsize,
}

struct FakeRun {
    skill: String,
    calls: u32,
}

impl Backend for FakeSim {
    fn load(&self) -> BoxFuture<'_, Result<(), BackendError>> {
        self.loads.fetch_add(1, Ordering::Relaxed);
        Box::pin(async { Ok(()) })
    }
    fn start<'a>(
        &'a self,
        skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        Box::pin(async move {
            Ok(Box::new(FakeRun {
                skill: skill.name.clone(),
                calls: 0,
            }) as Box<dyn Session>)
        })
    }
    fn describe(&self) -> String {
        "fake sim".into()
    }
}

impl Session for FakeRun {
    fn infer<'a>(&'a mut self, obs: &'a Value) -> BoxFuture<'a, Result<Step, BackendError>> {
        Box::pin(async move {
            self.calls += 1;
            let prompt = obs
                .get("prompt")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_owned();
            Ok(Step {
                actions: NdArray::filled_f32(10, 6, self.calls as f32),
                done: (self.calls == 2).then(|| "effects_seen".to_owned()),
                extra: vec![
                    ("sim_skill".into(), Value::Str(self.skill.clone())),
                    ("sim_prompt".into(), prompt.into()),
                ],
            })
        })
    }
}

const TOML: &str = r#"
[[skill]]
name = "pick_knife"
instruction = "Pick up the knife from the table"
parameters = ["?h - hand", "?o - knife"]
effects = ["holding(?h, ?o)"]
backend = "sim"

[[skill]]
name = "place_left"
instruction = "Place the object to the left of the plate"
parameters = ["?h - hand", "?o - movable", "?p - plate"]
preconditions = ["holding(?h, ?o)"]
effects = ["left_of(?o, ?p)", "not holding(?h, ?o)"]
backend = { kind = "scripted", horizon = 5, fill = 0.5, done_after = 1, done_reason = "effects_seen" }
"#;

#[tokio::test]
async fn a_factory_plugs_in_an_outside_backend() {
    let sim = Arc::new(FakeSim::default());
    let shared = sim.clone();
    let bank = Bank::builder()
        .registry(Registry::from_toml_str(TOML).unwrap())
        .factory("sim", move |_spec| Ok(shared.clone() as Arc<dyn Backend>))
        .metadata("robot", "so101".into())
        .build()
        .await
        .unwrap();
    assert_eq!(sim.loads.load(Ordering::Relaxed), 1);
    assert_eq!(bank.metadata().get("robot"), Some(&Value::from("so101")));
    let kinds: Vec<&str> = bank
        .metadata()
        .get("skills")
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.get("backend").unwrap().as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["sim", "scripted"]);

    // In process, without the network: the same Connection the server uses.
    let bank = Arc::new(bank);
    let mut conn = bank.connection();
    let r1 = conn
        .call(Value::map([("prompt", "pick up the knife".into())]))
        .await
        .unwrap();
    assert_eq!(r1.get("skill"), Some(&Value::from("pick_knife")));
    assert_eq!(r1.get("done"), Some(&Value::Bool(false)));
    // The backend saw the client's own prompt (the bank inserts the instruction
    // only when there is none).
    assert_eq!(
        r1.get("sim_prompt"),
        Some(&Value::from("pick up the knife"))
    );
    assert_eq!(conn.running(), Some("pick_knife"));
    let r2 = conn
        .call(Value::map([("skill", "pick_knife".into())]))
        .await
        .unwrap();
    assert_eq!(r2.get("done_reason"), Some(&Value::from("effects_seen")));
    assert_eq!(
        r2.get("sim_prompt"),
        Some(&Value::from("Pick up the knife from the table"))
    );
    assert_eq!(conn.running(), None);

    let r3 = conn
        .call(Value::map([("skill", "place_left".into())]))
        .await
        .unwrap();
    let a = r3.get("actions").unwrap().as_ndarray().unwrap();
    assert_eq!(a.shape(), &[5, 6]);
    assert!(a.to_vec::<f32>().unwrap().iter().all(|&x| x == 0.5));
    assert_eq!(r3.get("done_reason"), Some(&Value::from("effects_seen")));
}

#[tokio::test]
async fn construction_errors_name_the_skill() {
    let e = Bank::builder()
        .registry(Registry::from_toml_str(TOML).unwrap())
        .build()
        .await
        .unwrap_err();
    assert!(matches!(e, BankError::UnknownKind { .. }));
    assert_eq!(
        e.to_string(),
        "skill \"pick_knife\": no backend of kind \"sim\" (known kinds: openpi, scripted)"
    );

    let bad = TOML
        .replace("horizon = 5", "horizon = -5")
        .replace("backend = \"sim\"", "backend = \"scripted\"");
    let e = Bank::builder()
        .registry(Registry::from_toml_str(&bad).unwrap())
        .build()
        .await
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "skill \"place_left\": backend.horizon: must be a non-negative integer, got -5"
    );

    let no_url = "[[skill]]\nname = \"a\"\ninstruction = \"b\"\nbackend = \"openpi\"\n";
    let e = Bank::builder()
        .registry(Registry::from_toml_str(no_url).unwrap())
        .build()
        .await
        .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("skill \"a\": backend.url: missing"),
        "{e}"
    );

    struct Broken;
    impl Backend for Broken {
        fn load(&self) -> BoxFuture<'_, Result<(), BackendError>> {
            Box::pin(async { Err(BackendError::Policy("weights not found".into())) })
        }
        fn start<'a>(
            &'a self,
            _: &'a SkillSpec,
        ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
            Box::pin(async { Err(BackendError::Policy("unreachable".into())) })
        }
        fn describe(&self) -> String {
            "broken policy".into()
        }
    }
    let e = Bank::builder()
        .skill(SkillSpec::new("x", "y"), Arc::new(Broken))
        .build()
        .await
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "skill \"x\": loading broken policy failed: policy failed: weights not found"
    );
    assert!(matches!(
        Bank::builder().build().await.unwrap_err(),
        BankError::Empty
    ));
}
