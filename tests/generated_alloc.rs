//! The generated observers do not allocate: a counting global allocator sees no allocation
//! in 20 000 steps of the bank and of each observer type (this thread only).

#[path = "../lda-runtime/tests/common/counting.rs"]
mod counting;
use counting::allocations;

#[path = "common/servo.rs"]
mod servo_gen;
use servo_gen::{sample, servo};

#[test]
fn steps_do_not_allocate() {
    let dt = 1.0 / 20_000.0;
    let (y, u, r) = sample(0.0);
    let mut bank = servo::Bank::new(0.0, &y, &u, &r);
    let mut d1 = servo::D1::new(0.0, &y, &u, &r);
    let mut d2 = servo::D2::new(0.0, &y, &u, &r);
    let mut d3 = servo::D3::new(0.0, &y, &u, &r);
    let mut finite = 0usize;
    let before = allocations();
    for k in 1..=20_000 {
        let (y, u, r) = sample(k as f64 * dt);
        let e = bank.step(&y, &u, &r, dt);
        let ([e1], [e2], [e3]) = (
            d1.step(&y, &u, &r, dt),
            d2.step(&y, &u, &r, dt),
            d3.step(&y, &u, &r, dt),
        );
        let single = [e1, e2, e3];
        finite += e
            .iter()
            .chain(&single)
            .filter(|e| e.additive.is_finite())
            .count();
        // The bank and the single observers are the same observers.
        assert_eq!(e, single, "at sample {k}");
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 20 000 steps");
    assert_eq!(finite, 6 * 20_000, "every estimate is finite");
    assert_eq!(bank.state(0), d1.state(0));
    assert_eq!((bank.integral(2), bank.state(3)), (d3.integral(0), &[][..]));
    // The counter does count.
    let v = std::hint::black_box(vec![1u8; 16]);
    assert_eq!(allocations() - before, 1, "{}", v.len());
}
