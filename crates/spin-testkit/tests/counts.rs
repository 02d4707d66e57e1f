#[global_allocator]
static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;

#[test]
fn counts_this_threads_allocations_only() {
    assert_eq!(
        spin_testkit::allocations_during(|| drop(std::hint::black_box(Vec::<u64>::with_capacity(
            4
        )))),
        1
    );
    assert_eq!(
        spin_testkit::allocations_during(|| assert_eq!(std::hint::black_box(2u64).pow(10), 1024)),
        0
    );
    let other = std::thread::spawn(|| (0..100).map(|i| vec![i; 10]).collect::<Vec<_>>());
    let n = spin_testkit::allocations_during(|| {
        std::thread::sleep(std::time::Duration::from_millis(5))
    });
    other.join().unwrap();
    assert_eq!(n, 0, "another thread's allocations were counted");
}
